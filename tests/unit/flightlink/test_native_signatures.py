"""Every ctypes binding of a C kernel against the kernel's own prototypes: each module declares its
functions once (SIGNATURES: name -> (restype, argtypes)); here each declaration is held against the
prototype parsed from the C source and the headers it includes, so a parameter added, dropped or
retyped in C and not in Python fails. The suite runs with native_build.CHECK_CALLS (tests/conftest.py):
every bound call then converts its arguments by those argtypes, so a call site passing the wrong
kind or count fails too."""
import ctypes
import re

import pytest

from fleet.live.agent.native import stt, telemetry
from fleet.sim.native import batch as sim_batch
from fleet.sim.native import formation as sim_formation
from flightlink.native import build as native_build
from sitl.native import link_reader, step

BINDINGS = [(step.SIGNATURES, step.SOURCE), (link_reader.SIGNATURES, link_reader.SOURCE),
            (telemetry.SIGNATURES, telemetry.SOURCE), (stt.SIGNATURES, stt.SOURCE),
            (sim_batch.SIGNATURES, sim_batch.SOURCE), (sim_formation.SIGNATURES, sim_formation.SOURCE),
            (sim_batch.SIMD_SIGNATURES, sim_batch.SIMD_SOURCE)]
SCALARS = {"double": ctypes.c_double, "int": ctypes.c_int, "int32_t": ctypes.c_int32, "int64_t": ctypes.c_int64,
           "uint32_t": ctypes.c_uint32, "uint64_t": ctypes.c_uint64, "void": None}


def c_prototypes(source) -> dict:
    """{name: (return type, [parameter types])} of every function defined in source and its headers."""
    out = {}
    for path in [source, *native_build._headers(source)]:
        text = re.sub(r"/\*.*?\*/|//[^\n]*", "", path.read_text(), flags=re.S)
        for m in re.finditer(r"^(?!static\b)([A-Za-z_][\w \t*]*?)\b(\w+)\s*\(([^)]*)\)\s*\{", text, re.M):
            params = [p.strip() for p in m.group(3).split(",") if p.strip() not in ("", "void")]
            out[m.group(2)] = (m.group(1).strip(), [re.sub(r"\s*\b\w+$", "", p) for p in params])
    return out


def ctype_of(c_type: str):
    """The ctypes type a C type is bound as: any pointer a pointer, a scalar its ctypes twin."""
    if "*" in c_type:
        return "pointer"
    return SCALARS[c_type.replace("const ", "").strip()]


def bound_as(t):
    if t is ctypes.c_void_p or (isinstance(t, type) and issubclass(t, ctypes._Pointer)):
        return "pointer"
    return t


def mismatches(signatures: dict, source) -> list[str]:
    protos, out = c_prototypes(source), []
    for name, (restype, argtypes) in signatures.items():
        if name not in protos:
            out.append(f"{name}: not defined in {source.name} or its headers")
            continue
        ret, params = protos[name]
        want = [ctype_of(ret)] + [ctype_of(p) for p in params]
        got = [bound_as(restype)] + [bound_as(a) for a in argtypes]
        if want != got:
            out.append(f"{name}: C {ret} ({', '.join(params)}), bound {got}")
    return out


@pytest.mark.parametrize("signatures, source", BINDINGS, ids=[s.name for _, s in BINDINGS])
def test_every_binding_declares_its_c_prototype(signatures, source):
    assert mismatches(signatures, source) == []


def test_a_declaration_that_drifts_from_the_c_prototype_is_caught():
    """GIVEN vehicle_tick(double *io, const VehicleParams *p, double dt) WHEN a binding declares dt an
    int, drops it, or names a function C lacks THEN each is reported, naming the function."""
    for drift in [(None, (native_build.PTR, native_build.PTR, ctypes.c_int)),
                  (None, (native_build.PTR, native_build.PTR)),
                  (ctypes.c_int, (native_build.PTR, native_build.PTR, ctypes.c_double))]:
        found = mismatches({"vehicle_tick": drift}, step.SOURCE)
        assert len(found) == 1 and found[0].startswith("vehicle_tick: C void (double *, const VehicleParams *, double), bound"), found
    assert mismatches({"vehicle_tock": (None, ())}, step.SOURCE) == [
        "vehicle_tock: not defined in vehicle_kernel.c or its headers"]


def test_the_suite_checks_every_bound_call_by_its_argtypes():
    """GIVEN the suite's CHECK_CALLS WHEN a per-step function is bound THEN it carries its argtypes,
    and a call of the wrong arity is refused by ctypes instead of reading garbage."""
    assert native_build.CHECK_CALLS
    try:
        lib = native_build.load(step.SOURCE)
    except (native_build.KernelUnavailable, OSError) as exc:
        pytest.skip(f"no C kernel here: {exc}")
    fn = native_build.bind(lib, "vehicle_fast_setpoint", step.SIGNATURES)
    assert tuple(fn.argtypes) == step.SIGNATURES["vehicle_fast_setpoint"][1]
    with pytest.raises(TypeError, match="2 arguments"):
        fn(None)
