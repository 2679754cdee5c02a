"""graspkit quality: SynGrasp's indices, the ellipsoids, the grasp wrench space and SoftGrasp's classes."""

from __future__ import annotations

import dataclasses
import json

from .common import progress


def add_parser(sub) -> None:
    p = sub.add_parser("quality", help="quality indices, ellipsoids, grasp wrench space and classification",
                        description="The quality measures of a grasp (graspkit.quality): from a spec, or from a matrix "
                        "file's G and J (and S) alone, e.g. a SynGrasp .mat without stiffness.")
    p.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    p.add_argument("--mu", type=float, help="friction coefficient for the grasp wrench space (default: a spec's "
                    "MJCF; a matrix file needs it)")
    p.add_argument("--json", action="store_true", help="print {quality, classification} as JSON")
    p.add_argument("--names", choices=("graspkit", "syngrasp"), default="graspkit", help="array names of a matrix file")


def run(args) -> int:
    """The quality measures alone: from a spec, or from a matrix file's G and J (and S), no
    stiffness needed; a file with the whole model gets the ellipsoids too."""
    import numpy as np

    from ..errors import MatrixFileError
    from ..model.friction import cones_for
    from ..quality.classification import classify
    from ..quality.indices import quality_indices
    from ..quality.summary import GraspQuality
    from ..quality.wrench_space import wrench_space

    if args.file.endswith(".toml"):
        from ..analysis import analyze
        from ..scene.grasp import load_grasp

        grasp = load_grasp(args.file, progress=progress)
        cones = grasp.friction_cones()
        if args.mu is not None:
            cones = dataclasses.replace(cones, mu=np.full(cones.mu.size, args.mu))
        quality = analyze(grasp.model, quality=True, cones=cones).quality
    else:
        from ..io.matrixfile import contact_normals, kinematic_arrays, load_matrix_file

        arrays = kinematic_arrays(args.file, names=args.names)
        G, J = arrays["G"], arrays["J"]
        sizes = [int(c) for c in arrays["contact_sizes"]]
        cones, extra = None, []
        if args.mu is not None:
            cones = cones_for(G.shape[0], sizes, args.mu)
            normals = contact_normals(args.file, len(sizes))
            if normals is not None:
                cones = dataclasses.replace(cones, normals=normals)
            else:
                extra.append("no array 'normals' in the file: each contact's normal is taken as its first fc component "
                             "(graspkit's contact frames); give normals for other frames, or the cones are wrong")
        sg = np.linalg.svd(G, compute_uv=False)
        if sg.size < G.shape[0] or sg[-1] <= 1e-12 * sg[0]:  # some object motion no contact sees: no closure
            notes = [f"G is not of full row rank ({sg.size and int(np.sum(sg > 1e-12 * sg[0]))} of {G.shape[0]}): some "
                     "object motion no contact resists, so no force closure, and SynGrasp's indices on G^+ are "
                     "undefined (not computed)"] + extra
            gws = None if cones is None else wrench_space(G, cones)
            quality = GraspQuality(None, None, {}, gws, classify(G, J), tuple(notes))
            return _print_quality(args, quality)
        try:  # the whole model: every measure
            from ..analysis import analyze

            quality = analyze(load_matrix_file(args.file, names=args.names), quality=True, cones=cones).quality
        except MatrixFileError:  # G and J only: the kinematic measures
            notes = ["the file holds no stiffness: the ellipsoids are not computed"]
            if cones is None:
                notes.append("the grasp wrench space needs friction coefficients: give --mu")
            quality = GraspQuality(quality_indices(G, J), quality_indices(G, J @ arrays["S"]) if "S" in arrays else None,
                                   {}, wrench_space(G, cones) if cones is not None else None, classify(G, J),
                                   tuple(notes + extra))
        else:
            quality = dataclasses.replace(quality, notes=quality.notes + tuple(extra))
    return _print_quality(args, quality)


def _print_quality(args, quality) -> int:
    if args.json:
        print(json.dumps({"quality": quality.to_dict(), "classification": quality.classification.to_dict()}, indent=1))
    else:
        print("\n".join(quality.report_lines()))
    return 0
