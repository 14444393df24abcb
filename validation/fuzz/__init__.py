"""Fuzz the FMUs' FMI interface: random FMI 2.0/3.0 call sequences with random values.

A run fuzzes one model's FMUs (SphericalRobot or SphericalRobotFreeYoke): the
value references, states and invalid value references (the ends of the gaps
of its variable table) are that model's. `python -m spherical_robot.fuzz`
fuzzes every model, one run each with the same seed and number of calls, or
the one --model names.

Every fuzz call is one FMI function on one of one to three live instances
(Co-Simulation and Model Exchange, FMI 2.0 and FMI 3.0), mostly in an order
the standard allows and sometimes not, with value references valid and
invalid and values drawn from ordinary ones and from 0, negative, huge, tiny,
NaN and +-Inf. Pointers and buffers are always valid and of the size passed:
the standard lets an FMU crash on anything else. A run fails on

  - a crash or a sanitizer report: the sanitizer build aborts the process
    (tests/test_fuzz.py runs this module in a subprocess and also looks for
    the reports' text),
  - a hang: one FMI call taking longer than call_timeout_s ends the process,
  - a Float64 value returned with status OK or Warning that is not finite,
  - a status that is not an FMI status, and a few contracts cheap to check
    on the way (log messages, lastSuccessfulTime, freed FMU states, the
    number of states, Instantiate's NULL on bad arguments),
  - with LeakSanitizer on (sanitizers.fuzz_env(), which --sanitize uses): memory the
    FMU allocated and did not free by the end of the run, when every
    instance has been freed.

A run is deterministic for its model, seed, calls and versions (the FMU is,
and all choices come from one random.Random), so a finding replays exactly:

    python -m spherical_robot.fuzz --calls 20000 --seed 1 [--model M] [--sanitize] [--fmu-dir DIR]
    python -m spherical_robot.fuzz ... --trace-from K   # print every call from index K on
    python -m spherical_robot.fuzz ... --keep-going     # the first finding of each kind, all in one run

The CLI's `spherical-robot fuzz` takes the same arguments.

The parts, one job each: `values` (the model's table and the random arguments), `instances` (the
fuzzer's model of a live instance), `actions` (what can be done to an
instance, one method each), `calls` (one call: counted, checked, recorded),
`checks` (what fails a run), `heap` (the C arrays the FMU sees), `watchdog`
(a hang ends the process), `sanitizers` (their environment, the leak check,
the death callback), `runner` (a run from start to statistics), `report`
(the text) and `cli`. The FMI 2 / 3 differences are spherical_robot.fmu.fmi's.
"""
