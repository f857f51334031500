"""``ffc import-modelica``: a linear SISO servo model from Modelica source to ffcore.model/1 JSON."""

from __future__ import annotations

from pathlib import Path

from ..common import add_quiet_option
from ..outdir import FILE
from ..progress import Progress


def register(sub) -> None:
    p = sub.add_parser(
        "import-modelica", help="read a linear SISO servo model from a Modelica file into a model file",
        description="Read a linear SISO model from Modelica source and write its poles, zeros and gain "
                    "(ffcore.model/1). A model built from library blocks (Modelica Standard Library 4: "
                    "Modelica.Blocks.Continuous, Modelica.Mechanics.Translational, ...) is flattened against the "
                    "library found with --library or MODELICAPATH by the Modelica compiler rumoca "
                    "(pip install 'ffcore[modelica]'); a self-contained model (plain der(x) = ... equations, "
                    "what export-modelica writes) is read without a library. Only the equations the output "
                    "depends on must be linear.")
    p.add_argument("file", metavar="FILE.mo", help="the Modelica file")
    p.add_argument("--class", dest="class_name", metavar="NAME", default=None,
                   help="the class to import, e.g. Pkg.Stage (default: the file's only linear SISO model)")
    p.add_argument("--library", metavar="DIR", action="append", default=[],
                   help="a directory holding Modelica libraries (as MODELICAPATH entries: DIR/Modelica/package.mo), "
                        "or a library's own folder; repeatable; searched before MODELICAPATH")
    p.add_argument("--out", metavar="MODEL.json", required=True, help="the model file to write")
    p.add_argument("--name", default=None, help="model name in the JSON (default: from the file)")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FILE),))


def run(args) -> int:
    from ffcore.modelfile import save_model

    from ..modelica import import_model

    progress = Progress(quiet=args.quiet)
    out = Path(args.out)
    result = import_model(args.file, class_name=args.class_name, name=args.name, library=args.library,
                          progress=progress)
    for note in result.notes:
        progress(f"note: {note}")
    save_model(result.model, out)
    m = result.model
    n_rhp = int((m.zeros.real > 0).sum())
    progress(f"wrote {out}: {result.class_name} (flattened by {m.source.get('flattened_by', result.reader)}) -> "
             f"{m.poles.size} poles, {m.zeros.size} zeros ({n_rhp} in the right half plane), DC gain {m.dc_gain:.6g}")
    return 0
