"""What the hybrid chunks do to be fast, checked against a second computation of the same numbers.

- The servo chunk generated for the servo's sparsity (a per-joint servo's A is block-diagonal)
  against the dense chunk on CasADi's virtual machine, and its updates against the servo's law
  evaluated here in numpy on the chunk's own states; with the winding currents, the rate after an
  update (the step's mechanics with the new command's current rates) against the held rate
  evaluated afresh with the new command. A servo outside the generated sparsity is refused.
- The compile flags (vector instructions, no contraction into fused multiply-adds) give the
  numbers of ``-O2``.
- The recorded rows, blocks and single samples, stack as the list of rows they replace.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("adam.casadi")

import compliantctl  # noqa: E402
from compliantctl.errors import ParameterError  # noqa: E402
from compliantctl.hybrid import HybridSettings  # noqa: E402
from compliantctl.hybrid.compiled_servo import LinearServo, servo_constants, servo_functions, \
    servo_patterns  # noqa: E402
from compliantctl.hybrid.drive_law import quasi_static_currents  # noqa: E402
from compliantctl.hybrid.recorded_rows import RecordedRows  # noqa: E402
from compliantctl.verify.hybrid_drives import drive_effects  # noqa: E402
from compliantctl.verify.scenarios.scenario import NonlinearOptions  # noqa: E402

from conftest import REPO  # noqa: E402

LEGS = REPO / "plants" / "ccub-legs.toml"
CORNERS = np.column_stack([HybridSettings().sole.vertices, np.zeros(4)])
STEP = 5e-4


@pytest.fixture(scope="module")
def legs():
    """The legs, every drive effect (winding currents, backlash, cogging) and a per-joint servo."""
    model = compliantctl.load_plant(LEGS)
    params = model.params
    n = len(params.joint_names)
    effects = drive_effects(model, NonlinearOptions(), STEP)
    assert effects.windings, "the default effects have the winding currents as states"
    rng = np.random.default_rng(13)
    # per joint: 2 states, measurements θ_j and θm_j (rows j and n + j), a stable A block, D a PD-like gain
    nc, ny = 2 * n, 2 * n
    a, b, c, d = np.zeros((nc, nc)), np.zeros((nc, ny)), np.zeros((n, nc)), np.zeros((n, ny))
    for j in range(n):
        s, m = slice(2 * j, 2 * j + 2), [j, n + j]
        a[s, s] = np.array([[0.9, 0.05], [-0.05, 0.8]]) + 0.01 * rng.standard_normal((2, 2))
        b[s, m] = rng.standard_normal((2, 2))
        c[j, s] = rng.standard_normal(2)
        d[j, m] = [-20.0, -60.0]  # [V/rad]
    op = params.operating_point()
    servo = LinearServo(A=a, B=b, C=c, D=d, rows=np.arange(2 * n),
                        offset=np.concatenate([op.joint_angles, op.motor_angles]), quanta=np.zeros(ny), delay_steps=1)
    x0 = np.concatenate([op.joint_angles, op.motor_angles, np.zeros(2 * n)])
    x0 += np.concatenate([np.full(2 * n, 1e-3), np.full(2 * n, 0.2)]) * rng.standard_normal(4 * n)
    u0 = 2.0 * rng.standard_normal(n)
    law = effects.law_parameters
    x0 = np.concatenate([x0, quasi_static_currents(u0, x0[3 * n:], law)])
    return params, effects, servo, x0, u0, rng


def _signals(rng, steps, n, ny):
    flags = (np.arange(1, steps + 1) % 2 == 0).astype(float)
    noise = 1e-5 * rng.standard_normal((steps, ny)) * flags[:, None]
    refs = 1e-3 * rng.standard_normal((steps, ny)) * flags[:, None]
    ff = rng.standard_normal((steps, n)) * flags[:, None]
    return flags, noise, refs, ff


def test_the_sparse_servo_chunk_is_the_dense_one_and_the_servos_law(legs):
    """Generated for the servo's sparsity (A: 40 of its 400 entries) the chunk computes what the dense
    chunk computes (CasADi's VM, 1e-12), and each update is the law z⁺ = A z + B v, u = C z + D v on
    the chunk's own step-end state (numpy here, 1e-12); the delayed command is applied one sample later."""
    params, effects, servo, x0, u0, rng = legs
    n = len(params.joint_names)
    nc, ny = servo.A.shape[0], len(servo.rows)
    slots, columns = np.arange(n), np.arange(5 * n)
    constants = servo_constants(servo, slots, columns)
    assert sum(int(m.sum()) for m in servo_patterns(constants)[:1]) == 4 * n, "A is block-diagonal"
    steps = 8
    flags, noise, refs, ff = _signals(rng, steps, n, ny)
    z0, p0 = 0.1 * rng.standard_normal(nc), rng.standard_normal(n)
    law = effects.law_parameters
    sparse = servo_functions(params, False, CORNERS, nc, ny, effects=effects.actuator_effects, windings=True,
                             structure=constants)
    dense = servo_functions(params, False, CORNERS, nc, ny, effects=effects.actuator_effects, windings=True,
                            compile_c=False)
    args = (x0, 0.0, 0, 0.0, STEP, u0, law, (z0, p0), constants, flags, noise, refs, ff)
    xs, fs, us, samples, zs, ps = sparse.chunk(*args)
    ref = dense.chunk(*args)
    for name, mine, other in zip(("X", "F", "U", "S", "Z", "P"), (xs, fs, us, samples, zs, ps), ref):
        assert np.abs(mine - other).max() <= 1e-12 * max(np.abs(other).max(), 1.0), f"{name}: sparse against dense"
    z, pending, held = z0, p0, u0
    a, b, c, d = servo.A, servo.B, servo.C, servo.D
    for j in range(steps):
        if flags[j]:
            v = xs[j][servo.rows] - servo.offset + noise[j] - refs[j]
            u_new = c @ z + d @ v
            z = a @ z + b @ v
            held, pending = ff[j] + pending, u_new
        assert np.abs(zs[j] - z).max() <= 1e-12 * np.abs(z).max(), f"servo state after step {j}"
        assert np.abs(us[j] - held).max() <= 1e-12 * np.abs(held).max(), f"command after step {j}"
        assert np.abs(ps[j] - pending).max() <= 1e-12 * np.abs(pending).max(), f"pending command after step {j}"


def test_the_rate_after_an_update_is_the_held_rate_of_the_new_command(legs):
    """With the winding currents the command enters only the currents' rates, so a sample step's rate
    reuses the step's mechanics: against the mode's held rate evaluated afresh (CasADi's VM) at the
    step's end state with the new command, and the old command's rate differs in the currents only."""
    from compliantctl.hybrid.compiled_modes import casadi_mode_functions
    params, effects, servo, x0, u0, rng = legs
    n = len(params.joint_names)
    nc, ny = servo.A.shape[0], len(servo.rows)
    constants = servo_constants(servo, np.arange(n), np.arange(5 * n))
    flags, noise, refs, ff = _signals(rng, 4, n, ny)
    chunk = servo_functions(params, True, CORNERS, nc, ny, effects=effects.actuator_effects, windings=True,
                            structure=constants)
    xs, fs, us, *_ = chunk.chunk(x0, 0.0, 0, 0.0, STEP, u0, effects.law_parameters, (np.zeros(nc), u0), constants,
                                 flags, noise, refs, ff)
    held_rate = casadi_mode_functions(params, True, CORNERS, effects.actuator_effects, True)["held_rate"]
    for j in np.flatnonzero(flags):
        fresh = np.asarray(held_rate(xs[j], us[j], effects.law_parameters)).ravel()
        assert np.abs(fs[j] - fresh).max() <= 1e-10 * np.abs(fresh).max(), f"the rate after the update at step {j}"
        before = np.asarray(held_rate(xs[j], us[j - 1], effects.law_parameters)).ravel()
        assert np.abs(before[:4 * n] - fresh[:4 * n]).max() <= 1e-12 * np.abs(fresh[:4 * n]).max(), \
            "the mechanics' rate does not depend on the command"
        assert np.abs(before[4 * n:] - fresh[4 * n:]).max() > 1e-3 * np.abs(fresh[4 * n:]).max(), \
            "the currents' rates do (a new command)"


def test_a_servo_outside_the_generated_sparsity_is_refused(legs):
    """The chunk multiplies by the nonzeros it was generated for; an A with another entry is an error
    naming the matrix, not a silently dropped gain."""
    params, effects, servo, x0, u0, rng = legs
    n = len(params.joint_names)
    nc, ny = servo.A.shape[0], len(servo.rows)
    constants = servo_constants(servo, np.arange(n), np.arange(5 * n))
    chunk = servo_functions(params, False, CORNERS, nc, ny, effects=effects.actuator_effects, windings=True,
                            structure=constants)
    other = servo.A.copy()
    other[0, -1] = 1e-3
    coupled = (other, *constants[1:])
    flags, noise, refs, ff = _signals(rng, 2, n, ny)
    with pytest.raises(ParameterError, match=r"servo chunk: A .*outside the sparsity"):
        chunk.chunk(x0, 0.0, 0, 0.0, STEP, u0, effects.law_parameters, (np.zeros(nc), u0), coupled, flags, noise,
                    refs, ff)


def test_the_compile_flags_round_as_o2(legs, tmp_path, monkeypatch):
    """A mode's rate compiled with the chunks' flags (vector instructions, no fused multiply-adds)
    against the same C at ``-O2``, at random states: the same numbers (1e-15 relative; every
    operation is rounded as at -O2)."""
    import casadi as cs
    from compliantctl.compile_cache import c_compiler, compiled_library
    from compliantctl.hybrid.compiled_modes import casadi_mode_functions, compile_flags
    from compliantctl.legs.fast_dynamics import CompiledFunction
    cc = c_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("COMPLIANTCTL_CACHE", str(tmp_path / "cache"))
    params, effects, *_ = legs
    n = len(params.joint_names)
    rate = casadi_mode_functions(params, True, CORNERS, effects.actuator_effects)["rate"]

    def write(build):
        gen = cs.CodeGenerator("rate.c", {"with_header": False})
        gen.add(rate)
        gen.generate(str(build) + "/")
        return build / "rate.c"
    rng = np.random.default_rng(5)
    op = params.operating_point()
    states = [np.concatenate([op.joint_angles, op.motor_angles, np.zeros(2 * n)])
              + np.concatenate([np.full(2 * n, 2e-2), np.full(2 * n, 0.5)]) * rng.standard_normal(4 * n)
              for _ in range(5)]
    commands = [rng.standard_normal(n) for _ in states]
    out = {}
    for flags in (("-O2",), compile_flags()):
        lib = compiled_library("test_hybrid_rate_flags", write, compiler=cc, flags=flags)
        fn = CompiledFunction(lib, "hybrid_rate", 2, (4 * n,))
        out[flags] = np.array([fn(x, u) for x, u in zip(states, commands)])
    o2, fast = out.values()
    assert np.abs(fast - o2).max() <= 1e-15 * np.abs(o2).max(), f"{compile_flags()} against -O2"


def test_recorded_rows_stack_as_the_list_of_rows():
    """Rows appended one by one, blocks (arrays and iterables), the last one replaced after a block and
    after a row: the same array as np.array of the list of rows."""
    rng = np.random.default_rng(0)
    rows, plain = RecordedRows(), []
    for step in range(6):
        if step % 2:
            block = rng.standard_normal((3, 4))
            rows.extend(block)
            plain.extend(block)
        else:
            row = rng.standard_normal(4)
            rows.append(row)
            plain.append(row)
        if step in (1, 2):
            new = rng.standard_normal(4)
            rows[-1] = new
            plain[-1] = new
        assert np.array_equal(rows[-1], plain[-1]) and len(rows) == len(plain)
    rows.extend(np.zeros((0, 4)))
    assert np.array_equal(rows.array(), np.array(plain))
    times, labels = RecordedRows(), RecordedRows()
    times.append(0.0)
    times.extend(0.5 * k for k in range(1, 4))
    labels.append("double")
    labels.extend(["single_right"] * 3)
    assert np.array_equal(times.array(), [0.0, 0.5, 1.0, 1.5])
    assert list(labels.array()) == ["double"] + ["single_right"] * 3
    with pytest.raises(IndexError):
        RecordedRows()[-1]
