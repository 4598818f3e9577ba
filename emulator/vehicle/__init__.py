"""The vehicle around the brake: its parameter sets, the road surfaces, a run's setup and stop figures."""
