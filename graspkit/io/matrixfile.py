"""Matrix files: a grasp model stored as named arrays in ``.npz`` or MATLAB ``.mat``.

Array names: ``G, J, Kc, Kq, Ks`` (required), ``S`` (default identity: fully actuated),
``Qj, Uj, Ug, Sigma`` (default zero), ``Qg`` (rolling contacts only; default none) and
``contact_sizes`` (c_i per contact, needed for per-contact stiffness blocks; default one block).
Another actuation chain is named by a string array ``actuation`` (e.g.
``"compliant_joints,adaptive_synergy"``; default the soft synergy) and brings its own
parameters instead of ``Kq, Ks, S, Sigma``: ``R, Kt`` (required) and ``Ke`` for an adaptive
synergy, ``Kq`` for compliant joints, ``Ks`` for a compliant synergy, ``S`` and ``Sigma`` for a
hard synergy (see :mod:`graspkit.model.actuation`). Stiffnesses may be stored as a scalar, a
vector (diagonal, or one value per contact), a (ncontacts, c_i, c_i) stack or a full matrix.
``.npz`` files are read with ``allow_pickle=False``: an array of Python objects is refused,
never unpickled.

``names="syngrasp"`` reads the names the SynGrasp MATLAB toolbox uses (its ``hand`` and
``object`` fields): ``G, J, S, Kq`` as they are, ``Ks`` (its contact stiffness, or ``Kc`` as
SGcontactStiffness names it) as K_c, ``Kz``
(its synergy stiffness) as K_sigma, and its geometric terms ``Kjq, Kju, Ksz`` as Q_j, U_j,
Sigma (same signs: SynGrasp's joint stiffness U_q = J^T P_q + K_jq + K_ju V_q is eq. (8)
solved with eq. (2) at U_g = 0). SynGrasp has no U_g; with zero preload the FGM is exactly
SynGrasp's quasi-static model, so graspkit's response to dsigma_r equals SGquasistatic's.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError, MatrixFileError
from ..model.actuation import actuation
from ..model.grasp_model import GraspModel
from .atomic import atomic_path, check_writable

__all__ = ["check_npz", "MAX_ARRAY_BYTES", "kinematic_arrays", "REQUIRED", "OPTIONAL", "SUFFIXES", "NAME_SETS", "read_arrays", "load_matrix_file", "save_matrix_file"]

REQUIRED = ("G", "J", "Kc", "Kq", "Ks")
OPTIONAL = ("S", "Qj", "Uj", "Ug", "Qg", "Sigma", "contact_sizes", "R", "Kt", "Ke", "actuation")
SUFFIXES = (".npz", ".mat")
_STIFFNESS = ("Kc", "Kq", "Ks", "Kt", "Ke")
#: parameters an actuation chain cannot do without (the others have defaults)
_REQUIRED_BY = ("Kq", "Ks", "R", "Kt")
#: file name -> graspkit name, per naming convention
NAME_SETS = {
    "graspkit": {n: n for n in REQUIRED + OPTIONAL},
    # flat: SGquasistatic's Ks for the contact stiffness, or object.Kc saved flat as Kc (one of them)
    "syngrasp": {"G": "G", "J": "J", "S": "S", "Ks": "Kc", "Kc": "Kc", "Kq": "Kq", "Kz": "Ks", "Kjq": "Qj", "Kju": "Uj",
                 "Ksz": "Sigma", "contact_sizes": "contact_sizes",
                 # SynGrasp's structs, saved as they are (save grasp.mat hand object): object.Kc is set by
                 # SGcontactStiffness (SGquasistatic only renames it Ks)
                 "object.G": "G", "object.Kc": "Kc", "hand.J": "J", "hand.S": "S", "hand.Kq": "Kq", "hand.Kz": "Ks",
                 "hand.Kjq": "Qj", "hand.Kju": "Uj", "hand.Ksz": "Sigma"},
}
#: SynGrasp's struct fields read from a .mat (every other field of its hand and object is ignored)
STRUCT_FIELDS = {"hand": ("J", "S", "Kq", "Kz", "Kjq", "Kju", "Ksz"), "object": ("G", "Kc", "normals")}


#: arrays a matrix file may hold beside the model: each contact's normal (into the object) in the
#: coordinates of its fc components, (n, 3) or SynGrasp's (3, n)
CONTACT_ARRAYS = ("normals",)


def contact_normals(path: str | Path, n: int) -> np.ndarray | None:
    """The ``normals`` array of a matrix file as (n, 3) unit rows, or None when it has none."""
    raw = read_arrays(path)
    key = "normals" if "normals" in raw else "object.normals" if "object.normals" in raw else None
    if key is None:
        return None
    a = np.asarray(raw[key], dtype=float)
    if a.shape == (3, n) and a.shape != (n, 3):
        a = a.T
    if a.shape != (n, 3) or not np.all(np.isfinite(a)) or np.any(np.linalg.norm(a, axis=1) == 0):
        raise MatrixFileError(f"{path}: array 'normals' must hold {n} finite non-zero 3-vectors, one per contact "
                              f"((n, 3) or (3, n)); got shape {a.shape}")
    return a / np.linalg.norm(a, axis=1, keepdims=True)


#: the largest array graspkit reads from a file (a grasp's matrices are kilobytes to megabytes)
MAX_ARRAY_BYTES = 1 << 30


def _check_size(path: Path, name: str, shape, itemsize: int) -> None:
    n = int(np.prod([int(x) for x in shape], dtype=object)) * int(itemsize)
    if n > MAX_ARRAY_BYTES:
        raise MatrixFileError(f"{path}: array {name!r} declares shape {tuple(int(x) for x in shape)} ({n / 2**30:.3g} GiB); "
                              f"graspkit reads arrays up to {MAX_ARRAY_BYTES / 2**30:g} GiB")


def check_npz(path: str | Path) -> None:
    """Every member's header of the ``.npz`` at ``path`` read (not its data): a truncated member,
    a header that is not numpy's, an object array or one that declares more than
    :data:`MAX_ARRAY_BYTES` is a :class:`MatrixFileError` naming it."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                name = info.filename.removesuffix(".npy")
                with z.open(info) as f:
                    try:
                        version = np.lib.format.read_magic(f)
                        header = {(1, 0): np.lib.format.read_array_header_1_0,
                                  (2, 0): np.lib.format.read_array_header_2_0}.get(version)
                        if header is None:
                            raise ValueError(f"npy format version {version} is not one graspkit reads")
                        shape, _, dtype = header(f)
                    except (ValueError, EOFError, SyntaxError) as exc:
                        raise MatrixFileError(f"{path}: member {name!r} is not a readable numpy array "
                                              f"({str(exc).splitlines()[0] if str(exc) else 'truncated'})") from None
                if dtype.hasobject:
                    raise MatrixFileError(f"{path}: array {name!r} holds Python objects; graspkit reads numeric arrays "
                                          "only and never unpickles")
                _check_size(path, name, shape, dtype.itemsize)
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise MatrixFileError(f"{path}: not a readable .npz archive ({exc})") from None


def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a ``.npz`` or ``.mat`` file by name, with clear errors for bad files."""
    path = Path(path)
    if path.is_dir():
        raise MatrixFileError(f"{path} is a folder; expected a grasp spec (.toml) or a matrix file ({', '.join(SUFFIXES)})")
    if path.suffix.lower() == ".xml":
        beside = path.with_suffix(".toml")
        raise MatrixFileError(f"{path} is an MJCF scene; graspkit reads a grasp spec (.toml) that names it (the "
                              "spec keys: docs/reference/spec.md)" + (f": {beside} is beside it" if beside.is_file() else ""))
    if path.suffix.lower() not in SUFFIXES:
        raise MatrixFileError(f"{path}: unknown file type {path.suffix or '(none)'!r}; expected a grasp spec (.toml) or a "
                              f"matrix file ({', '.join(SUFFIXES)})")
    if not path.is_file():
        raise MatrixFileError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        if not zipfile.is_zipfile(path):
            raise MatrixFileError(f"{path}: not a readable .npz archive (not a zip file; write it with numpy.savez)")
        check_npz(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                return {k: _plain(data, k, path) for k in data.files}
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise MatrixFileError(f"{path}: not a readable .npz archive ({exc})") from None
    import scipy.io

    try:
        declared = scipy.io.whosmat(str(path))
    except Exception:
        declared = []  # loadmat below says what is wrong
    for name, shape, _ in declared:
        _check_size(path, name, shape, 8)

    try:
        data = scipy.io.loadmat(str(path), squeeze_me=False)
    except NotImplementedError:
        raise MatrixFileError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; save with -v7") from None
    except Exception as exc:  # scipy raises ValueError, TypeError, struct.error... on corrupt files
        raise MatrixFileError(f"{path}: not a readable MATLAB .mat file ({exc})") from None
    out = {}
    for key, value in data.items():
        if key.startswith("__"):
            continue
        if key in STRUCT_FIELDS and isinstance(value, np.ndarray) and value.dtype.names:
            out.update(_struct_fields(path, key, value))
            continue
        if not isinstance(value, np.ndarray) or value.dtype.kind not in ("biufU" if key == "actuation" else "biuf"):
            raise MatrixFileError(f"{path}: variable {key!r} is not a numeric array (MATLAB class {type(value).__name__})")
        out[key] = value
    return out


def _struct_fields(path: Path, name: str, value: np.ndarray) -> dict[str, np.ndarray]:
    """SynGrasp's numeric fields of a ``hand`` or ``object`` struct, as ``name.field``."""
    if value.size != 1:
        raise MatrixFileError(f"{path}: variable {name!r} is a struct array of {value.size}; expected one struct")
    out = {}
    for field in STRUCT_FIELDS[name]:
        if field not in value.dtype.names:
            continue
        item = value[field].ravel()[0]
        if not isinstance(item, np.ndarray) or item.dtype.kind not in "biuf":
            raise MatrixFileError(f"{path}: {name}.{field} is not a numeric array (MATLAB class {type(item).__name__})")
        out[f"{name}.{field}"] = item
    return out


def _plain(data, key: str, path: Path) -> np.ndarray:
    try:
        array = data[key]
    except ValueError as exc:  # object arrays were refused by their header (check_npz): this is damage
        raise MatrixFileError(f"{path}: array {key!r} is truncated or damaged ({str(exc).splitlines()[0]})") from None
    if array.dtype.kind not in ("biufU" if key == "actuation" else "biuf"):
        raise MatrixFileError(f"{path}: array {key!r} has dtype {array.dtype}; expected a numeric array")
    return array


def _stiffness_value(array: np.ndarray):
    if array.size == 1:
        return float(array.reshape(()))
    if array.ndim == 2 and min(array.shape) == 1:
        return array.ravel()
    return array


def kinematic_arrays(path: str | Path, *, names: str = "graspkit") -> dict[str, np.ndarray]:
    """G, J and, when the file holds them, S and contact_sizes, by graspkit's names: what the
    kinematic quality measures need (no stiffness)."""
    path = Path(path)
    if names not in NAME_SETS:
        raise MatrixFileError(f"names {names!r} is unknown; expected one of {', '.join(NAME_SETS)}")
    mapping = NAME_SETS[names]
    raw = read_arrays(path)
    out = {mapping[k]: np.asarray(v, dtype=float) for k, v in raw.items() if mapping.get(k) in ("G", "J", "S", "contact_sizes")}
    missing = [n for n in ("G", "J") if n not in out]
    if missing:
        raise MatrixFileError(f"{path}: missing array(s) {', '.join(missing)} (found: {', '.join(sorted(raw)) or 'none'})")
    if out["G"].ndim != 2 or out["J"].ndim != 2 or out["G"].shape[1] != out["J"].shape[0]:
        raise MatrixFileError(f"{path}: G {out['G'].shape} and J {out['J'].shape} must be matrices with G's columns = J's rows")
    if names == "syngrasp" and "contact_sizes" not in out and out["G"].shape[0] == 6 and out["G"].shape[1] % 3 == 0:
        out["contact_sizes"] = np.full(out["G"].shape[1] // 3, 3)
    for name in ("G", "J", "S"):
        if name in out and not np.all(np.isfinite(out[name])):
            raise MatrixFileError(f"{path}: array {name} has non-finite entries (NaN or inf); expected finite numbers")
    if "S" in out and (out["S"].ndim != 2 or out["S"].shape[0] != out["J"].shape[1]):
        raise MatrixFileError(f"{path}: S {out['S'].shape} must have one row per hand joint: J has {out['J'].shape[1]} "
                              "columns")
    c = out["G"].shape[1]
    if "contact_sizes" not in out and (c in (3, 4, 6) or (out["G"].shape[0] == 3 and c == 2)):
        out["contact_sizes"] = np.array([c])  # one contact holds every component
    if "contact_sizes" not in out:
        raise MatrixFileError(f"{path}: no array contact_sizes: give the number of fc components of each contact "
                              f"(3 hard finger, 4 soft finger, 6 complete; summing to G's {c} columns)")
    sizes = out["contact_sizes"].ravel()
    if not np.all(np.isfinite(sizes)) or np.any(sizes != np.round(sizes)) or np.any(sizes < 1) or sizes.sum() != c:
        raise MatrixFileError(f"{path}: contact_sizes {sizes.tolist()} must be whole numbers of at least 1 summing to G's "
                              f"{c} columns (one per fc component)")
    return out


def load_matrix_file(path: str | Path, *, names: str = "graspkit", warn=None) -> GraspModel:
    """Read a grasp model from a matrix file whose arrays follow the naming convention ``names``
    (see :data:`NAME_SETS`). ``warn(message)`` receives notes on ignored arrays."""
    path = Path(path)
    if names not in NAME_SETS:
        raise MatrixFileError(f"names {names!r} is unknown; expected one of {', '.join(NAME_SETS)}")
    mapping = NAME_SETS[names]
    raw = read_arrays(path)
    inverse: dict[str, str] = {}
    for theirs, ours in mapping.items():
        if "." not in theirs:
            inverse[ours] = f"{inverse[ours]} or {theirs}" if ours in inverse else theirs
    arrays = {}
    for key, value in raw.items():
        if key in mapping:
            if mapping[key] in arrays:
                given = [k for k in raw if mapping.get(k) == mapping[key]]
                raise MatrixFileError(f"{path}: {' and '.join(given)} both give {mapping[key]}; keep one")
            arrays[mapping[key]] = value
    chain = "soft_synergy"
    if "actuation" in arrays:
        value = arrays.pop("actuation")
        if value.dtype.kind != "U" or value.size != 1:
            raise MatrixFileError(f"{path}: array 'actuation' must be one string of part names separated by commas")
        chain = [p.strip() for p in str(value.ravel()[0]).split(",") if p.strip()]
    try:
        act = actuation(chain)
    except InputError as exc:
        raise MatrixFileError(f"{path}: array 'actuation': {exc}") from None
    required = ("G", "J", "Kc", *(n for n in act.parameters if n in _REQUIRED_BY))
    missing = [inverse.get(n, n) for n in required if n not in arrays]
    if missing:
        optional = [inverse[n] for n in OPTIONAL if n in inverse]
        raise MatrixFileError(
            f"{path}: missing array(s) {', '.join(missing)}; a matrix file ({names} names) for the actuation "
            f"{act.describe()} holds {', '.join(inverse.get(n, n) for n in required)} and optionally {', '.join(optional)} "
            f"(found: {', '.join(sorted(raw)) or 'none'})"
        )
    ignored = sorted(set(raw) - set(mapping) - set(CONTACT_ARRAYS) - {"object.normals"})
    if ignored and warn is not None:
        warn(f"{path}: ignored array(s) {', '.join(ignored)} (known {names} names: {', '.join(mapping)})")
    kwargs: dict = {"actuation": act}
    for name in REQUIRED + OPTIONAL:
        if name not in arrays or name == "actuation":
            continue
        value = arrays[name]
        if name in _STIFFNESS:
            value = _stiffness_value(value)
        elif name == "contact_sizes":
            value = [int(v) for v in np.asarray(value).ravel()]
        kwargs[name] = value
    G = np.asarray(kwargs["G"])
    if names == "syngrasp" and "contact_sizes" not in kwargs and G.ndim == 2 and G.shape[0] == 6 and G.shape[1] % 3 == 0:
        kwargs["contact_sizes"] = [3] * (G.shape[1] // 3)  # SynGrasp's hard-finger contacts
    try:
        return GraspModel(**kwargs)
    except InputError as exc:
        raise MatrixFileError(f"{path}: {exc}") from None


def save_matrix_file(path: str | Path, model: GraspModel, *, force: bool = False, extra: dict | None = None) -> Path:
    """Write ``model`` to ``path`` (``.npz`` or ``.mat``); refuses to overwrite unless ``force``."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise MatrixFileError(f"{path}: unknown file type {path.suffix!r}; expected one of {', '.join(SUFFIXES)}")
    if path.exists() and not force:
        raise MatrixFileError(f"{path} exists; refusing to overwrite it (pass force=True, or --force)")
    arrays = dict(model.arrays(), **(extra or {}))
    try:
        check_writable(path)
    except InputError as exc:
        raise MatrixFileError(str(exc)) from None
    # to a file handle: the name written is ``path`` itself (numpy appends .npz to other names)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        if path.suffix.lower() == ".npz":
            np.savez(f, **arrays)
        else:
            import scipy.io

            scipy.io.savemat(f, arrays)
    return path
