"""Scenarios: files that script a demand, faults and expectations, run offline or live with verdicts."""
