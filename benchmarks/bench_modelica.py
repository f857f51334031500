"""Cost of reading Modelica: ffcore's own reader against the compiler rumoca with the MSL (issue 14).

Times, each in a fresh Python process (the first compile in a process is the
one a user of ``ffc import-modelica`` waits for):

* ffcore's own reader on the paper's exported ``Stage.mo`` (no library);
* rumoca flattening ``examples/vendor_servo.mo``'s ``Servo`` against the MSL 4.1.0
  with rumoca's cache of parsed library files cold (an empty ``XDG_CACHE_HOME``)
  and warm, a second compile in the same process, and ``ffc``'s own cache of
  flattened models (a file read) and in-process cache;
* ffcore's grammar parsing the MSL files a servo model needs (the alternative
  to rumoca: reading the library with ffcore's own reader).

Prints the figures and writes them to docs/benchmarks.md (section ``modelica``).
Run:  FFC_SHARED=/path/to/shared python benchmarks/bench_modelica.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import machine, update_section  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def shared() -> Path:
    env = os.environ.get("FFC_SHARED")
    for c in ([Path(env)] if env else []) + [REPO.parent / "shared", REPO.parent.parent / "shared"]:
        if (c / "msl" / "4.1.0" / "Modelica" / "package.mo").is_file():
            return c
    sys.exit("bench_modelica: the MSL 4.1.0 source is not at <shared>/msl/4.1.0 (set FFC_SHARED)")


CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from ffc.modelica import import_model, compiler
t_import = time.perf_counter() - t0
args = json.loads(sys.argv[1])
out = {"import_s": t_import}
for i, step in enumerate(args["steps"]):
    if step.get("clear_memo"):
        compiler._MEMO.clear()
    t = time.perf_counter()
    r = import_model(step["file"], class_name=step.get("cls"), library=args["library"], environ={})
    out[f"step{i}_s"] = time.perf_counter() - t
    out[f"step{i}_poles"] = int(r.model.poles.size)
print(json.dumps(out))
"""


def child(steps, library, env_extra):
    env = {**os.environ, **env_extra}
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps({"steps": steps, "library": library})],
                       capture_output=True, text=True, env=env, cwd=REPO, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    msl = shared() / "msl" / "4.1.0"
    load = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        stage = tmp / "Stage.mo"
        subprocess.run([sys.executable, "-m", "ffc", "export-modelica", "--out", str(stage), "--quiet"],
                       cwd=REPO, check=True)
        own = child([{"file": str(stage), "cls": "Stage"}], [], {"FFCORE_CACHE_DIR": str(tmp / "none")})
        rows.append(("ffcore's reader, paper Stage.mo (no library), first import in a process", own["step0_s"]))
        servo = {"file": str(REPO / "examples" / "vendor_servo.mo"), "cls": "VendorServo.Servo"}
        chain = {"file": str(REPO / "examples" / "vendor_servo.mo"), "cls": "VendorServo.SignalChain"}
        cold = child([servo, chain], [str(msl)], {"FFCORE_CACHE_DIR": str(tmp / "cold"), "XDG_CACHE_HOME": str(tmp / "xdg")})
        rows.append(("rumoca + MSL, Servo, rumoca's library cache cold", cold["step0_s"]))
        rows.append(("rumoca + MSL, SignalChain, next compile in the same process", cold["step1_s"]))
        warm = child([servo], [str(msl)], {"FFCORE_CACHE_DIR": str(tmp / "ffc")})
        rows.append(("rumoca + MSL, Servo, rumoca's library cache warm (new process)", warm["step0_s"]))
        again = child([servo, servo], [str(msl)], {"FFCORE_CACHE_DIR": str(tmp / "ffc")})
        rows.append(("ffc's cache of flattened models (new process: a file read)", again["step0_s"]))
        rows.append(("ffc's in-process cache (same model again)", again["step1_s"]))
        py_import = own["import_s"]
    # the alternative: ffcore's own grammar on the MSL files a servo model needs
    from ffc.modelica import ModelicaError
    from ffc.modelica.parse import parse_file

    parse_rows = []
    for rel in ["Blocks/Continuous.mo", "Blocks/Interfaces.mo", "Blocks/Math.mo", "Units.mo",
                "Mechanics/Translational/Components/Mass.mo"]:
        t = time.perf_counter()
        try:
            parse_file(msl / "Modelica" / rel)
            outcome = "parsed"
        except ModelicaError as exc:
            outcome = "refused: " + str(exc).split(": ", 1)[-1][:70]
        parse_rows.append((rel, time.perf_counter() - t, outcome))
    lines = [f"Machine: {machine()}; load average {load[0]:.1f} when started (a shared machine: times are "
             "indicative, not precise). `import ffc.modelica` itself: "
             f"{py_import:.2f} s.", "", "| what | wall time [s] |", "|---|---|"]
    lines += [f"| {what} | {sec:.2f} |" for what, sec in rows]
    lines += ["", "ffcore's grammar on the library itself (the alternative to rumoca):", "",
              "| MSL file | time [s] | outcome |", "|---|---|---|"]
    lines += [f"| {rel} | {sec:.2f} | {outcome} |" for rel, sec, outcome in parse_rows]
    text = "\n".join(lines)
    print(text)
    update_section("modelica", "## Reading Modelica: ffcore's reader and rumoca with the MSL "
                   "(`benchmarks/bench_modelica.py`)\n\n" + text)


if __name__ == "__main__":
    main()
