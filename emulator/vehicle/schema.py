"""What a vehicle set and a road surface must contain: every parameter's dimension and bounds.

The values live in data files (``sets/*.toml``, ``surfaces.toml``), validated
by the same loader as the brake's parameter set (:func:`emulator.model.parameters.parse`).
Bounds are in SI.
"""

from __future__ import annotations

from emulator.model.coefficients import GEARS
from emulator.model.schema import INF, Spec

MM = 1e-3

#: section -> key -> Spec, in the order of docs/model.md, Vehicle.
VEHICLE_SCHEMA: dict[str, dict[str, Spec]] = {
    "vehicle": {
        "m": Spec("mass", 500.0, 100e3, "vehicle mass"),
        "L": Spec("length", 1.0, 10.0, "wheelbase"),
        "l_f": Spec("length", 0.0, 10.0, "centre of gravity behind the front axle (< L)"),
        "h": Spec("length", 0.0, 5.0, "centre of gravity height"),
        "f_r": Spec("1", 0.0, 0.1, "rolling resistance coefficient", low_inclusive=True),
        "c_dA": Spec("area", 0.0, 20.0, "drag area c_d A", low_inclusive=True),
        "rho": Spec("density", 0.0, 2.0, "air density", low_inclusive=True),
        "g": Spec("acceleration", 9.0, 10.5, "gravity"),
        "tau_pitch": Spec("time", 0.0, 2.0, "lag of the load transfer"),
        "t_f": Spec("length", 0.5, 4.0, "front track width (between the tyres' centres)"),
        "t_r": Spec("length", 0.5, 4.0, "rear track width (between the twin tyres' centres)"),
        "I_z": Spec("inertia", 0.0, 1e7, "yaw inertia about the centre of gravity"),
        "tau_roll": Spec("time", 0.0, 2.0, "lag of the lateral load transfer (the body's roll)"),
        "h_roll": Spec("1", 0.5, 3.0, "lever of the lateral load transfer, as a multiple of h"),
        "roll_gain": Spec("angle_per_acceleration", 0.0, 0.1, "roll angle per lateral acceleration"),
    },
    "wheels": {
        "r": Spec("length", 0.1, 1.5, "rolling radius"),
        "J_front": Spec("inertia", 0.0, 1000.0, "inertia of one front wheel end"),
        "J_rear": Spec("inertia", 0.0, 1000.0, "inertia of one rear wheel end"),
        "eps_omega": Spec("angular_velocity", 0.0, 10.0, "width of the brake's regularised sign"),
        "v_eps": Spec("velocity", 0.0, 10.0, "speed below which the slip is taken relative to v_eps"),
        "v_stick": Spec("velocity", 0.0, 1.0, "below it, a vehicle its brakes can hold on a grade is held"),
    },
    "tyre": {
        "k_mu": Spec("1", 0.0, 2.0, "factor of the tyre's friction on the Burckhardt surfaces"),
        "c_alpha_front": Spec("per_angle", 0.0, 50.0, "cornering stiffness per normal load, front tyre"),
        "c_alpha_rear": Spec("per_angle", 0.0, 50.0, "cornering stiffness per normal load, rear twin"),
    },
    "steering": {
        "ratio": Spec("1", 1.0, 100.0, "steering ratio: steering-wheel angle per road-wheel angle"),
    },
    "engine": {
        "n_idle": Spec("angular_velocity", 0.0, 200.0, "idle speed: the full-load curve's first point"),
        "n_peak_from": Spec("angular_velocity", 0.0, 300.0, "full-load curve: the peak torque from"),
        "n_peak_to": Spec("angular_velocity", 0.0, 300.0, "full-load curve: the peak torque to"),
        "n_fall": Spec("angular_velocity", 0.0, 400.0, "full-load curve: the corner before the governor"),
        "n_governor": Spec("angular_velocity", 0.0, 400.0, "full-load curve: 0 at the governed speed"),
        "T_idle": Spec("torque", 0.0, 10e3, "full-load torque at idle", low_inclusive=True),
        "T_peak": Spec("torque", 0.0, 10e3, "full-load (peak) torque"),
        "T_fall": Spec("torque", 0.0, 10e3, "full-load torque at n_fall", low_inclusive=True),
        "T_motoring": Spec("torque", 0.0, 2e3, "the engine's drag at pedal 0", low_inclusive=True),
        "T_reference": Spec("torque", 0.0, 10e3, "J1939's reference engine torque (100 %)"),
        "tau": Spec("time", 0.0, 5.0, "lag of the actual torque behind the commanded"),
        "I_e": Spec("inertia", 0.0, 100.0, "engine inertia, the flywheel's included"),
        "n_launch_0": Spec("angular_velocity", 0.0, 300.0, "launch: the engine's speed at pedal 0"),
        "n_launch_full": Spec("angular_velocity", 0.0, 300.0, "launch: the engine's speed at full pedal"),
    },
    "driveline": {
        **{f"i_{g}": Spec("1", 0.0, 30.0, f"gearbox ratio, gear {g}") for g in range(1, GEARS + 1)},
        "i_axle": Spec("1", 0.0, 20.0, "axle ratio"),
        "eta": Spec("1", 0.0, 1.0, "driveline efficiency, engine to wheels"),
        "first_gear": Spec("1", 1.0, GEARS, "the gear it starts in and shifts down to", low_inclusive=True),
        "n_up": Spec("angular_velocity", 0.0, 400.0, "shift up above this engine speed"),
        "n_down": Spec("angular_velocity", 0.0, 400.0, "shift down below this engine speed"),
        "t_shift": Spec("time", 0.0, 5.0, "a shift's time without torque", low_inclusive=True),
        "slip_hold": Spec("1", 0.0, 1.0, "no shift while a drive wheel's slip exceeds this"),
    },
    "air_supply": {
        "delivery": Spec("volume_flow", 0.0, 1.0, "the compressor's free-air delivery at n_delivery"),
        "n_delivery": Spec("angular_velocity", 0.0, 400.0, "the engine speed of that delivery"),
        "cut_out": Spec("pressure", 0.0, 2e6, "the governor stops delivery at this supply pressure (gauge)"),
        "cut_in": Spec("pressure", 0.0, 2e6, "... and starts it again at this (gauge)"),
        "valve_open": Spec("pressure", 0.0, 2e6, "a protection valve circuit opens at this supply pressure"),
        "valve_close": Spec("pressure", 0.0, 2e6, "... and close at this (gauge)"),
        "V_supply": Spec("volume", 0.0, 1.0, "the supply line between compressor and protection valve"),
        "d_valve": Spec("length", 0.0, 0.05, "bore of each circuit's check valve"),
    },
    "brakes": {
        "p_thr": Spec("pressure", 0.0, 300e3, "push-out pressure (gauge)", low_inclusive=True),
        "k_T_front": Spec("torque_per_pressure", 0.0, 1.0, "brake torque per chamber pressure, front"),
        "k_T_rear": Spec("torque_per_pressure", 0.0, 1.0, "brake torque per chamber pressure, rear"),
    },
    "modulator": {
        "d_inlet": Spec("length", 0.0, 20 * MM, "bore of the inlet solenoid I", low_inclusive=True),
        "d_exhaust": Spec("length", 0.0, 20 * MM, "bore of the exhaust solenoid E", low_inclusive=True),
        "tau_v": Spec("time", 0.0, 1.0, "response of a solenoid's opening (0: at once)", low_inclusive=True),
        "delta": Spec("pressure", 0.0, 200e3, "proportional band of the pressure-demand mode"),
    },
}

#: One road surface: its Burckhardt coefficients (a section of surfaces.toml).
SURFACE_SCHEMA: dict[str, Spec] = {
    "c1": Spec("1", 0.0, 3.0, "Burckhardt c1: the friction's rise"),
    "c2": Spec("1", 0.0, INF, "Burckhardt c2: the shape of the rise"),
    "c3": Spec("1", 0.0, 3.0, "Burckhardt c3: the fall beyond the peak", low_inclusive=True),
}
