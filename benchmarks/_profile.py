"""Where the time of a compiled chunk goes, by the finray source that made each operation.

``op_time_by_source(compiled, run, steps)`` runs a compiled chunk under ``jax.profiler``
(a Perfetto trace, read back as JSON), and sums the duration of each executed XLA operation
(a fusion, a copy, an FFT) under the innermost frame of its call stack that lies in a finray
module, as the compiled module's stack-frame table records it. ``stage_of`` maps its call
stack to a stage of the coupled step. Durations of operations that run side by side on several
cores are summed, so the totals can exceed the wall time.

This reads the compiled module's text (its ``FileNames``, ``FunctionNames``,
``FileLocations`` and ``StackFrames`` tables) and the trace's event names, which XLA and JAX
do not promise to keep: where either is missing it raises ``ProfileUnavailable`` with the
reason.
"""

from __future__ import annotations

import collections
import glob
import gzip
import json
import re
import tempfile
from typing import NamedTuple

import jax

TABLES = ("FileNames", "FunctionNames", "FileLocations", "StackFrames")


class ProfileUnavailable(RuntimeError):
    """The trace or the compiled module lacks what the attribution needs."""


def _tables(text: str):
    """The four stack-frame tables of a compiled module's text."""
    files, funcs, locs, frames = {}, {}, {}, {}
    section = None
    for line in text.splitlines():
        s = line.strip()
        if s in TABLES:
            section = s
            continue
        m = re.match(r"^(\d+) (.*)$", s)
        if section is None or m is None:  # a table ends at its first line that is not an entry
            section = None
            continue
        i, rest = int(m.group(1)), m.group(2)
        if section == "FileNames":
            files[i] = rest.strip('"')
        elif section == "FunctionNames":
            funcs[i] = rest.strip('"')
        else:
            kv = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", rest)}
            if section == "FileLocations":
                locs[i] = (kv["file_name_id"], kv["function_name_id"], kv["line"])
            else:
                frames[i] = (kv["file_location_id"], kv.get("parent_frame_id", 0))
    return files, funcs, locs, frames


def _source_of_ops(text: str):
    """Map each instruction name to its call stack, innermost frame first, as
    ``(path, function, line)`` triples."""
    files, funcs, locs, frames = _tables(text)
    if not frames:
        raise ProfileUnavailable("the compiled module's text has no stack-frame table")

    def chain(fid):
        out, seen = [], set()
        while fid in frames and fid not in seen:
            seen.add(fid)
            loc, parent = frames[fid]
            f, fn, line = locs[loc]
            out.append((files[f], funcs[fn], line))
            fid = parent - 1  # the table counts parents from 1; 0: no parent
        return out

    ops = {}
    for line in text.splitlines():
        m = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = .*stack_frame_id=(\d+)", line)
        if m:
            ops[m.group(1)] = chain(int(m.group(2)))
    return ops


def _module(path: str) -> str | None:
    """``finray.fluid.flow`` for a path ending in ``finray/fluid/flow.py`` (the last ``finray/``)."""
    if "finray/" not in path or not path.endswith(".py"):
        return None
    return "finray." + path.rsplit("finray/", 1)[1][:-3].replace("/", ".")


def finray_frame(stack):
    """The innermost frame of ``stack`` in a finray module, as ``module:function``
    (``finray.fluid.flow:momentum_rhs``), or ``None``."""
    for path, func, _ in stack:
        module = _module(path)
        if module:
            return module + ":" + func.split(".<locals>")[0]
    return None


DRIVERS = ("coupled_step", "_run_chunk", "run_coupled", "run_chunk", "step")


def stage_of(stack) -> str:
    """The stage of the coupled step an operation belongs to, from its whole call stack: the
    innermost finray frame outside ``finray.fluid`` decides (a fluid helper called by the
    window code counts as window work); an operation whose stack reaches the step's driver
    (``coupled_step``) through fluid frames only is fluid work."""
    fluid_seen = False
    for path, func, _ in stack:
        module = _module(path)
        if module is None:
            continue
        func = func.split(".<locals>")[0]
        if module.startswith("finray.fluid"):
            fluid_seen = True
            continue
        if func in DRIVERS:
            return "fluid (tendency, projection, boundary faces)" if fluid_seen else "coupling (step driver)"
        if "surface_forces" in func:
            return "surface forces (outputs)"
        if module.startswith("finray.bodies"):
            return "masks, windows, penalisation, source"
        if module.startswith("finray.mbd"):
            return "multibody (kinematics, momentum projection)"
        if module == "finray.coupling":
            return "coupling (window sums, inertia, momenta)"
        return "other finray"
    return "fluid (tendency, projection, boundary faces)" if fluid_seen else "other (copies, loop control)"


class Profile(NamedTuple):
    """Op time per step (seconds) by innermost finray frame and by stage."""

    by_frame: collections.Counter
    by_stage: collections.Counter


def op_time_by_source(compiled, run, steps: int) -> Profile:
    """:class:`Profile` of a compiled chunk of ``steps`` steps (``jax.stages.Compiled``, whose
    text names the operations), ``run()`` calling it, traced after one untraced run (the caller
    times the chunk: ``benchmarks/coupled_step.py``)."""
    ops = _source_of_ops(compiled.as_text())
    jax.block_until_ready(run())
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            jax.block_until_ready(run())
        found = glob.glob(f"{tmp}/**/*.trace.json.gz", recursive=True)
        if not found:
            raise ProfileUnavailable("jax.profiler wrote no Perfetto trace")
        with gzip.open(found[0]) as f:
            events = json.load(f).get("traceEvents", [])
    by_frame, by_stage = collections.Counter(), collections.Counter()
    for e in events:
        if e.get("ph") != "X" or e.get("name") not in ops:
            continue
        t = e["dur"] * 1e-6 / steps
        by_frame[finray_frame(ops[e["name"]])] += t
        by_stage[stage_of(ops[e["name"]])] += t
    if not by_frame:
        raise ProfileUnavailable("no event of the trace names an operation of the compiled module")
    return Profile(by_frame, by_stage)
