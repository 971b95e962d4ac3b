"""Fault scenarios (docs/design.md §6): the file format shared by ``bgfdi simulate`` and ``bgfdi inject``.

A scenario is a name and zero or more faults (zero faults = normal operation)::

    name = "resistance-ramp-rl"
    description = "optional free text"

    [[fault]]
    target = "R"          # parameter L R ke Je fe K Js fs rho | "Fx" | sensor (see below)
    wheel = "rl"          # fl fr rl rr; omitted (forbidden) for vehicle-level sensors speed, yaw_rate
    profile = "ramp"      # step | ramp | intermittent   (optional, default "step"; "ramp" for drift)
    start = 50.0          # s from the log's first sample, ≥ 0 (required)
    end = 120.0           # s, optional: the fault disappears at `end` (active on start ≤ t < end)
    rate = 0.0125         # ramp: change per second (additive, target's unit per s)
    max = 0.2             # ramp: optional cap on the change (same sign as rate)

Profile fields (all numbers finite; every other key is an error):

* ``step``:         ``value`` — the change while active.
* ``ramp``:         ``rate`` [unit/s], optional ``max`` — change ``rate·(t − start)``, capped at ``max``.
* ``intermittent``: ``value``, ``period`` [s] > 0, ``duty`` in (0, 1] — the change is ``value`` during
  the first ``duty·period`` of every period from ``start`` (a deterministic on/off pattern), 0 otherwise.

Targets:

* parameters ``L R ke Je fe K Js fs rho`` of one wheel's chain: additive change in the parameter's SI
  unit (H, Ω, V·s/rad, kg·m², N·m·s/rad, N·m/rad, kg·m², N·m·s/rad, m);
* ``Fx`` of one wheel: an external load force [N] added to that wheel's tire–road force (positive
  resists forward motion: an obstacle, a dragging brake);
* sensors ``voltage current motor_angle wheel_angle`` (per wheel) and ``speed yaw_rate`` (vehicle):
  the logged signal itself is corrupted; the fault needs ``kind``:

  ========  ==========================================================================  =============
  kind      effect on the measured signal y while active                                amplitude key
  ========  ==========================================================================  =============
  bias      y + b, b in the signal's unit (``value``; ramp: ``rate``/``max``)           ``value``
  drift     y + rate·(t − start), capped at ``max`` (= a bias with a ramp profile)      ``rate``
  gain      y·gain (step/intermittent); ramp: y·(1 + rate·(t − start)) capped           ``gain``
  stuck     y held at its value at the onset of each active interval                    —
  noise     y + σ·n, n ~ N(0, 1) seeded (ramp: σ = rate·(t − start), capped at max)      ``sigma``
  dropout   the samples become NaN (missing)                                            —
  ========  ==========================================================================  =============

  ``stuck`` and ``dropout`` take ``step`` or ``intermittent`` only. Encoder angles stay on their
  count grid: the change added to an angle is rounded to whole counts.

Errors name the file and the field, faults counted from 1 in file order:
``scenario.toml: fault[2].wheel: unknown wheel 'rx'``.

One-off faults on the command line (``--fault``), see :func:`parse_fault_option`::

    TARGET[:WHEEL][:PROFILE|KIND][:KEY=VALUE,KEY=VALUE,...]
    R:rl:ramp:start=50,rate=0.0125,max=0.2
    current:fr:bias:start=10,value=3
    speed:drift:start=5,rate=0.01,max=0.2
    Fx:fl:intermittent:start=20,value=300,period=2,duty=0.25

Field conditions of a simulated drive (``bgfdi simulate`` only): ``[[road]]`` segments (surface,
grade) and ``[speed_source]`` (latency, rate), see :mod:`.road`.

The package: :mod:`.model` (targets, :class:`Fault`, :class:`Scenario`), :mod:`.parse` (validation
of files and documents), :mod:`.option` (the ``--fault`` grammar), :mod:`.profiles` (the plant's
trajectories and the ground truth over a time base), :mod:`.sensors` (sensor faults on signals).
"""

from bgfdi_cli.scenario.model import (
    ENCODER_SIGNALS,
    FORCE_TARGETS,
    PARAMETER_TARGETS,
    PROFILES,
    SENSOR_KINDS,
    SENSOR_TARGETS,
    VEHICLE_TARGETS,
    Fault,
    Scenario,
)
from bgfdi_cli.scenario.option import parse_fault_option
from bgfdi_cli.scenario.parse import load_scenario, parse_fault, parse_scenario, scenario_from_options
from bgfdi_cli.scenario.profiles import PlantTrajectories, ground_truth, plant_trajectories
from bgfdi_cli.scenario.road import ROAD_COLUMNS, RoadSegment, SpeedSource, road_table
from bgfdi_cli.scenario.sensors import apply_sensor_faults, apply_sensor_faults_column

__all__ = [
    "ENCODER_SIGNALS",
    "FORCE_TARGETS",
    "PARAMETER_TARGETS",
    "PROFILES",
    "SENSOR_KINDS",
    "SENSOR_TARGETS",
    "VEHICLE_TARGETS",
    "Fault",
    "PlantTrajectories",
    "ROAD_COLUMNS",
    "RoadSegment",
    "Scenario",
    "SpeedSource",
    "apply_sensor_faults",
    "apply_sensor_faults_column",
    "ground_truth",
    "load_scenario",
    "parse_fault",
    "parse_fault_option",
    "parse_scenario",
    "plant_trajectories",
    "road_table",
    "scenario_from_options",
]
