"""The dependencies the modelDescriptions declare (from the derivation: fmu_src/codegen/
dependencies.py) cover every dependency the FMUs show: at random states, servo on and off, the
motors' limits on and off, every mode of the Coulomb floor, a change of any known changes only
the unknowns that declare it. FMI 2 and FMI 3 declare the same, and fmi3GetVariableDependencies
answers what the modelDescription says."""
from ctypes import byref, c_int, c_size_t, c_uint

import numpy as np
import pytest

from spherical_robot.codegen import variables
from spherical_robot.fmu import fmi

ROBOTS = [pytest.param(m, id=m.key) for m in variables.ROBOT_FMUS.values()]
# where the torques come from: the inputs alone, the servo, the servo within the motors' limits
# (small enough that the clamps hold at the states drawn below)
SETTINGS = {
    "servo-off": {"servo": False},
    "servo-on": {"servo": True},
    "servo-limited": {"servo": True, "T_s_max": 0.05, "T_p_max": 0.05, "psi_dot_max": 3.0,
                      "beta_dot_ref_max": 0.2},
}
# the Coulomb floor's modes, by the start values that put the robot in them
MODES = {"rolling": {}, "sliding": {"slip_x": 0.2, "slip_z": -0.1}, "flight": {"Y": 0.3, "Y_dot": 0.5}}


def _declared(fmu, phase):
    """{unknown name: {known name: kind}} of the FMI 3 modelDescription's lists for `phase`."""
    md = fmu.md
    lists = md.initialUnknowns if phase == "initial" else md.outputs + md.derivatives + md.eventIndicators
    return {u.variable.name: dict(zip((k.name for k in u.dependencies), u.dependenciesKind)) for u in lists}


def _unknown_names(fmu, phase):
    return list(_declared(fmu, phase))


def _draw_state(model, rng, mode):
    x = {}
    for v in model.slot_members("state"):
        scale = {"rad": 0.6, "rad/s": 2.0, "m": 0.5, "m/s": 0.3, "J": 1.0}[v.unit]
        x[v.name] = rng.uniform(-scale, scale)
    if model.floor == "coulomb":
        R_s = model.by_name["R_s"].start
        x.update(Y=R_s, Y_dot=0.0, slip_x=0.0, slip_z=0.0)
        if mode == "sliding":
            x.update(slip_x=rng.uniform(0.1, 0.3), slip_z=rng.uniform(-0.3, -0.1))
        if mode == "flight":
            x.update(Y=R_s + rng.uniform(0.05, 0.2), Y_dot=rng.uniform(0.1, 1.0))
    return x


def _changed_by(inst, unknowns, set_known, base, step):
    """The unknowns whose value changes at all where one known moves by step from base."""
    set_known(base)
    before = inst.get(unknowns)
    set_known(base + step)
    after = inst.get(unknowns)
    set_known(base)
    return {u for u, a, b in zip(unknowns, before, after) if not a == b}


def _cases(model):
    modes = MODES if model.floor == "coulomb" else {"rolling": {}}
    return [(s, m) for s in SETTINGS for m in modes]


@pytest.mark.parametrize("model", ROBOTS)
def test_every_dependency_the_fmu_shows_after_initialization_is_declared(all_fmus, model):
    fmu = fmi.FMU(all_fmus[model.key][3])
    declared = _declared(fmu, "running")
    unknowns = _unknown_names(fmu, "running")
    knowns = [v.name for v in model.variables if v.slot in ("state", "input")]
    states = [v.name for v in model.slot_members("state")]
    rng = np.random.default_rng(7)
    seen, undeclared = set(), []
    try:
        for setting, mode in _cases(model):
            for sample in range(3):
                inst = fmi.Instance(fmu, "me", f"deps-{setting}-{mode}-{sample}")
                try:
                    x = _draw_state(model, rng, mode)
                    inst.set({**SETTINGS[setting], **MODES.get(mode, {})} if model.floor == "coulomb"
                             else SETTINGS[setting])
                    inst.initialize()
                    u = {n: rng.uniform(-1.0, 1.0) for n in ("T_s", "T_p", "psi_dot_ref", "beta_ref")}
                    inst.set(u)
                    inst.set_continuous_states([x[n] for n in states])
                    if model.floor == "coulomb":
                        assert inst.get(["contact_mode"])[0] == list(MODES).index(mode), (setting, mode)
                    for k in knowns:
                        if k in x:
                            def set_known(value, k=k):
                                inst.set_continuous_states([value if n == k else x[n] for n in states])
                            base = x[k]
                        else:
                            def set_known(value, k=k):
                                inst.set({k: value})
                            base = u[k]
                        for changed in _changed_by(inst, unknowns, set_known, base, 1e-5 * (1 + abs(base))):
                            seen.add((changed, k))
                            if k not in declared[changed]:
                                undeclared.append((setting, mode, changed, k))
                finally:
                    inst.free()
    finally:
        fmu.close()
    assert not undeclared, f"{model.identifier}: undeclared dependencies {sorted(set(undeclared))[:20]}"
    # the test can fail: most declared dependencies show (the rest are zero in the modes and
    # settings drawn, such as a saturation flag's)
    n_declared = sum(len(d) for d in declared.values())
    assert len(seen) > 0.7 * n_declared, (len(seen), n_declared)


@pytest.mark.parametrize("model", ROBOTS)
def test_every_dependency_the_fmu_shows_in_initialization_is_declared(all_fmus, model):
    """A change of a parameter, a state's start value or an input before initialization changes
    only the initial unknowns that declare it."""
    fmu = fmi.FMU(all_fmus[model.key][3])
    declared = _declared(fmu, "initial")
    unknowns = _unknown_names(fmu, "initial")
    floats = [v for v in model.variables
              if (v.causality in ("parameter", "input") or v.slot == "state") and v.type == "Float64"]
    undeclared = []
    try:
        for setting, mode in _cases(model):
            start = {**SETTINGS[setting], **MODES[mode]}

            def initial(change):
                inst = fmi.Instance(fmu, "me", "deps-initial")
                try:
                    inst.set({**start, **change})
                    inst.enter_initialization_mode()
                    return inst.get(unknowns)
                finally:
                    inst.free()

            base = {v.name: start.get(v.name, v.start) for v in floats}
            before = initial({})
            for v in floats:
                after = initial({v.name: base[v.name] * (1 + 1e-5) + 1e-5})
                undeclared += [(setting, mode, u, v.name) for u, a, b in zip(unknowns, before, after)
                               if not a == b and v.name not in declared[u]]
            # and the servo's switch itself, a Boolean
            flipped = initial({"servo": not start["servo"]})
            undeclared += [(setting, mode, u, "servo") for u, a, b in zip(unknowns, before, flipped)
                           if not a == b and "servo" not in declared[u]]
    finally:
        fmu.close()
    assert not undeclared, f"{model.identifier}: undeclared dependencies {sorted(set(undeclared))[:20]}"


def test_the_measured_outputs_depend_on_no_input(all_fmus):
    """What breaks the robot-controller loop: phi, theta, theta_dot, psi_dot (the controller's
    inputs) depend on the robot's states alone, in every robot FMU and FMI version."""
    for m in variables.ROBOT_FMUS.values():
        for version in (2, 3):
            md = fmi.FMU(all_fmus[m.key][version]).md
            for u in md.outputs:
                if u.variable.name in variables.MEASURED:
                    assert u.dependencies == [u.variable], (m.identifier, version, u.variable.name)
                    assert u.dependenciesKind == ["constant"]


def test_the_paper_robot_declares_what_its_structure_is(all_fmus):
    """The counts of the paper's rolling model: the issue measured 10 nonzero of the 80 output x
    input derivatives (the 4 saturation flags' entries are structural, zero almost everywhere)
    and 52 of 165 derivative x (input, state) entries."""
    md = fmi.FMU(all_fmus["paper"][3]).md
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    out_in = sum(1 for u in md.outputs for k in u.dependencies if k.name in inputs)
    der = sum(len(u.dependencies) for u in md.derivatives)
    assert (out_in, der) == (14, 52)


@pytest.mark.parametrize("model", [pytest.param(m, id=m.key) for m in variables.FMUS.values()])
def test_fmi2_and_fmi3_declare_the_same(all_fmus, model):
    md2, md3 = (fmi.FMU(all_fmus[model.key][v]).md for v in (2, 3))

    def lists(md):
        return [{u.variable.name: [(k.name, kind) for k, kind in zip(u.dependencies, u.dependenciesKind)]
                 for u in unknowns} for unknowns in (md.outputs, md.derivatives, md.initialUnknowns)]
    two, three = lists(md2), lists(md3)
    for a, b in zip(two, three):
        assert {k: sorted(v) for k, v in a.items()} == {k: sorted(v) for k, v in b.items()}


@pytest.mark.parametrize("model", [pytest.param(m, id=m.key) for m in variables.FMUS.values()])
def test_fmi3_get_variable_dependencies_answers_the_model_description(all_fmus, model):
    fmu = fmi.FMU(all_fmus[model.key][3])
    kinds = {0: "independent", 1: "constant", 2: "fixed", 3: "tunable", 4: "discrete", 5: "dependent"}
    vr_name = {v.valueReference: v.name for v in fmu.md.modelVariables}

    def answers(inst):
        out = {}
        for v in fmu.md.modelVariables:
            n = c_size_t(99)
            assert inst.call("GetNumberOfVariableDependencies", v.valueReference, byref(n)) == fmi.OK
            dep_elements, known, known_elements, kind = (c_size_t * max(n.value, 1))(), (c_uint * max(n.value, 1))(), \
                (c_size_t * max(n.value, 1))(), (c_int * max(n.value, 1))()
            assert inst.call("GetVariableDependencies", v.valueReference, dep_elements, known, known_elements,
                             kind, n.value) == fmi.OK
            if n.value:
                out[v.name] = {vr_name[known[i]]: kinds[kind[i]] for i in range(n.value)}
                assert list(dep_elements[:n.value]) == [0] * n.value
        return out

    def in_table(phase):
        return {u: k for u, k in _declared(fmu, phase).items() if k}

    inst = fmi.Instance(fmu, "cs", "deps-c", strict=False)
    try:
        inst.enter_initialization_mode()
        assert answers(inst) == in_table("initial")
        inst.exit_initialization_mode()
        assert answers(inst) == in_table("running")
        # a wrong count is an Error naming the variable, and nothing is written
        n = len(in_table("running")[model.outputs_to_plot[0]]) if model.outputs_to_plot[0] in in_table("running") else 0
        buf = (c_uint * 4)(7, 7, 7, 7)
        st = inst.call("GetVariableDependencies", fmu.vr[model.outputs_to_plot[0]], (c_size_t * 4)(), buf,
                       (c_size_t * 4)(), (c_int * 4)(), n + 1)
        assert st == fmi.ERROR and list(buf) == [7, 7, 7, 7]
        assert inst.call("GetNumberOfVariableDependencies", 999999, byref(c_size_t())) == fmi.ERROR
    finally:
        inst.free()
        fmu.close()


def test_the_controller_declares_what_its_law_reads(all_fmus):
    """beta_ref follows every measured input and phi_ref at a sample instant; psi_dot_ref none."""
    fmu = fmi.FMU(all_fmus["controller"][3])
    declared = _declared(fmu, "running")
    inputs = [v.name for v in variables.CONTROLLER.variables if v.causality == "input"]
    outputs = [v.name for v in variables.CONTROLLER.variables if v.causality == "output"]
    base = {"phi": 0.3, "theta": 0.05, "theta_dot": -0.2, "psi_dot": 0.5, "phi_ref": 0.1}
    shown = set()
    inst = fmi.Instance(fmu, "cs", "deps-controller")
    try:
        inst.set(base)
        inst.initialize()
        t = 0.0
        for k in inputs:
            inst.set(base)
            inst.do_step(t, 0.01)
            t += 0.01
            before = inst.get(outputs)
            inst.set({k: base[k] + 1e-3})
            inst.do_step(t, 0.01)      # the next sample reads the input
            t += 0.01
            after = inst.get(outputs)
            shown |= {(o, k) for o, a, b in zip(outputs, before, after) if a != b}
    finally:
        inst.free()
        fmu.close()
    assert all(k in declared[o] for o, k in shown)
    assert {k for o, k in shown if o == "beta_ref"} == set(inputs)
