"""Reading and writing MDP files (JSON, .npz) and resolving ``SPEC_OR_FILE`` arguments.

JSON object keys (all arrays as nested lists):
  P           dense S x A x S transition probabilities, or
  transitions list of [s, a, s', p] (repeated entries add up), with n_states and n_actions;
  r           dense S x A rewards, or
  rewards     list of [s, a, r] (missing pairs are 0; repeated entries add up);
  reward_noise optional Gaussian reward noise: a standard deviation for every pair, a dense
              S x A array, or a list of [s, a, sigma] (missing pairs are 0, a pair at most
              once); r stays the mean reward;
  start       optional distribution over states (default: all mass on state 0);
  terminal    optional list of terminal states;  gamma  optional discount in [0, 1);
  states, actions  optional lists of unique names;  n_states, n_actions  sizes.
The .npz format uses the same names as arrays (states/actions as string arrays). Unknown
keys, NaN/Infinity literals and strings where numbers belong are errors naming the key.
A ``transitions`` file whose dense kernel would exceed ``SPARSE_FROM_BYTES`` (256 MiB, about
2,900 states with 4 actions) loads as a ``SparseMDP`` (successor lists), never densely.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from pgexplore.errors import InvalidMDPError, MDPFileError
from pgexplore.inputs import checked, read_text
from pgexplore.inputs import kind as _kind
from pgexplore.mdp.checks import MAX_DENSE_BYTES, check_dense_size
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SPARSE_FROM_BYTES, SparseMDP, sparse_mdp

KEYS = ("P", "transitions", "r", "rewards", "reward_noise", "start", "terminal", "gamma", "states",
        "actions", "n_states", "n_actions", "name")


def _reject_constant(token: str) -> float:
    raise MDPFileError(f"the JSON literal {token} is not allowed: every number must be finite")


def _int(key: str, value: object) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            return int(value)
        raise MDPFileError(f"{key} must be an integer, got {value!r}")
    return int(value)


def _numbers(key: str, value: object) -> np.ndarray:
    """Return a JSON/npz value as a float array, refusing strings, booleans and ragged lists."""
    def check(x: object, path: str) -> None:
        if isinstance(x, list):
            for i, y in enumerate(x):
                check(y, f"{path}[{i}]")
        elif isinstance(x, bool) or not isinstance(x, (int, float)):
            raise MDPFileError(f"{path} must be a number, got {x!r}")
        elif isinstance(x, int) and abs(x) > FLOAT_MAX:
            raise MDPFileError(f"{path} = {str(x)[:12]}... (an integer of {len(str(abs(x)))} "
                               "digits) is beyond the range of a float64 number")

    if isinstance(value, np.ndarray):
        if not (np.issubdtype(value.dtype, np.floating) or np.issubdtype(value.dtype, np.integer)):
            raise MDPFileError(f"{key} must hold numbers, got an array of dtype {value.dtype}")
        return value
    check(value, key)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except ValueError:
        raise MDPFileError(f"{key} is not a rectangular array (rows of unequal length)") from None
    return arr


FLOAT_MAX = float(np.finfo(np.float64).max)


def _size(data: dict, key: str) -> int | None:
    if key not in data:
        return None
    n = _int(key, data[key])
    if n <= 0:
        raise InvalidMDPError(f"{key} = {n} must be at least 1")
    return n


def mdp_from_dict(data: dict, source: str = "<dict>") -> FiniteMDP:
    """Build a FiniteMDP from the documented key set (see the module docstring)."""
    if not isinstance(data, dict):
        raise MDPFileError(f"{source}: the top level must be an object with keys such as P and r")
    unknown = [k for k in data if k not in KEYS]
    if unknown:
        raise MDPFileError(f"{source}: unknown key {unknown[0]!r}; known keys: {', '.join(KEYS)}")
    n_states, n_actions = _size(data, "n_states"), _size(data, "n_actions")
    if ("P" in data) == ("transitions" in data):
        raise MDPFileError(f"{source}: give exactly one of P (dense) or transitions (list)")
    if ("r" in data) == ("rewards" in data):
        raise MDPFileError(f"{source}: give exactly one of r (dense) or rewards (list)")
    if "P" in data:
        P = _numbers("P", data["P"])
        if P.ndim != 3:
            raise InvalidMDPError(f"P must have rank 3 (S x A x S), got shape {P.shape}")
        for key, n, axis in (("n_states", n_states, 0), ("n_actions", n_actions, 1)):
            if n is not None and P.shape[axis] != n:
                raise InvalidMDPError(f"P has shape {P.shape} but {key} = {n}")
        n_states, n_actions = P.shape[0], P.shape[1]
    else:
        if n_states is None or n_actions is None:
            raise MDPFileError(f"{source}: transitions needs n_states and n_actions")
        if n_states * n_actions * n_states * 8 > SPARSE_FROM_BYTES:
            return _sparse_from_dict(data, n_states, n_actions, source)
        check_dense_size(n_states, n_actions)
        P = np.zeros((n_states, n_actions, n_states))
        rows = _numbers("transitions", data["transitions"])
        if rows.size and (rows.ndim != 2 or rows.shape[1] != 4):
            raise MDPFileError(f"transitions must be a list of [s, a, s', p], got shape {rows.shape}")
        for k, (s, a, s2, p) in enumerate(rows.reshape(-1, 4)):
            idx = _index_triplet("transitions", k, (s, a, s2), (n_states, n_actions, n_states))
            P[idx] += p
    if "r" in data:
        r = _numbers("r", data["r"])
    else:
        r = np.zeros((n_states, n_actions))
        rows = _numbers("rewards", data["rewards"])
        if rows.size and (rows.ndim != 2 or rows.shape[1] != 3):
            raise MDPFileError(f"rewards must be a list of [s, a, r], got shape {rows.shape}")
        for k, (s, a, value) in enumerate(rows.reshape(-1, 3)):
            idx = _index_triplet("rewards", k, (s, a), (n_states, n_actions))
            r[idx] += value
    start = _numbers("start", data["start"]) if "start" in data else None
    terminal = data.get("terminal", ())
    if not isinstance(terminal, (list, tuple, np.ndarray)):
        raise MDPFileError(f"terminal must be a list of state indices, got {terminal!r}")
    terminal = [_int(f"terminal[{i}]", t) for i, t in enumerate(np.asarray(terminal).tolist())]
    gamma = data.get("gamma")
    if isinstance(gamma, np.ndarray):
        gamma = gamma.item()
    if gamma is not None and (isinstance(gamma, bool) or not isinstance(gamma, (int, float))):
        raise MDPFileError(f"gamma must be a number, got {gamma!r}")
    names = {}
    for key in ("states", "actions"):
        if key in data:
            value = data[key]
            value = value.tolist() if isinstance(value, np.ndarray) else value
            if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
                raise MDPFileError(f"{key} must be a list of strings")
            names[key] = [_text(f"{key}[{i}]", x) for i, x in enumerate(value)]
    name = _text("name", str(data.get("name", Path(source).stem if source != "<dict>" else "mdp")))
    return FiniteMDP(P=P, r=r, start=start, gamma=gamma, terminal=terminal,
                     state_names=names.get("states"), action_names=names.get("actions"), name=name,
                     reward_noise=_reward_noise(data, n_states, n_actions))


def _text(key: str, value: str) -> str:
    """A name as the results' files and the terminal write it: valid Unicode. JSON's escapes
    allow a lone surrogate (``"\\ud800"``), which no UTF-8 file or console can hold: refused
    here, naming the key, rather than as a traceback once results are written."""
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        shown = value.encode("utf-8", "backslashreplace").decode()
        raise MDPFileError(f"{key} \"{shown}\" is not valid Unicode (a lone surrogate at character "
                           f"{exc.start})") from None
    return value


def _reward_noise(data: dict, S: int, A: int) -> np.ndarray | float | None:
    """The ``reward_noise`` key: None, a number, a dense (S, A) array, or [s, a, sigma] rows
    (each pair at most once); values are checked by ``check_reward_noise``, which names the
    pair."""
    if "reward_noise" not in data:
        return None
    value = _numbers("reward_noise", data["reward_noise"])
    if value.ndim == 0 or value.shape == (S, A):
        return value
    if value.ndim != 2 or value.shape[1] != 3:
        raise MDPFileError(f"reward_noise must be a number, an {S} x {A} array or a list of "
                           f"[s, a, sigma], got shape {value.shape}")
    noise = np.zeros((S, A))
    seen = set()
    for k, (s, a, sigma) in enumerate(value):
        idx = _index_triplet("reward_noise", k, (s, a), (S, A))
        if idx in seen:
            raise MDPFileError(f"reward_noise[{k}]: state {idx[0]}, action {idx[1]} is given twice")
        seen.add(idx)
        if not sigma >= 0:
            raise InvalidMDPError(f"reward_noise[{k}]: sigma = {sigma} for state {idx[0]}, action "
                                  f"{idx[1]} must be >= 0")
        noise[idx] = sigma
    return noise


def _index_rows(key: str, rows: np.ndarray, width: int, bounds: tuple) -> np.ndarray:
    """The index columns of a ``transitions``/``rewards`` list as ints, checked all at once;
    the first bad row gets the message ``_index_triplet`` gives."""
    if rows.size and (rows.ndim != 2 or rows.shape[1] != width):
        raise MDPFileError(f"{key} must be a list of {width}-entry rows, got shape {rows.shape}")
    rows = rows.reshape(-1, width)
    idx = rows[:, :len(bounds)]
    bad = (idx != np.floor(idx)) | (idx < 0) | (idx >= np.asarray(bounds))
    if bad.any():
        k = int(np.flatnonzero(bad.any(axis=1))[0])
        _index_triplet(key, k, tuple(idx[k]), bounds)
    return idx.astype(np.int64)


def _sparse_from_dict(data: dict, S: int, A: int, source: str) -> SparseMDP:
    """A ``transitions`` file as successor lists (the dense kernel would be too large); one
    whose lists cannot fit either (S A (4 + 8 + 8) bytes at one successor per pair, above the
    dense limit) is refused naming the size, before anything is allocated."""
    least = S * A * 20
    if least > MAX_DENSE_BYTES:
        raise InvalidMDPError(
            f"an MDP with n_states={S} and n_actions={A} needs at least {least / 2**30:.1f} GiB as "
            f"successor lists (a dense P would need {S * A * S * 8 / 2**30:.1f} GiB), above the "
            f"limit of {MAX_DENSE_BYTES / 2**30:.0f} GiB")
    rows = _numbers("transitions", data["transitions"])
    idx = _index_rows("transitions", rows, 4, (S, A, S))
    p = rows.reshape(-1, 4)[:, 3]
    # Repeated (s, a, s') entries add up; each (s, a) keeps its successors in state order.
    key = (idx[:, 0] * A + idx[:, 1]) * S + idx[:, 2]
    uniq, inv = np.unique(key, return_inverse=True)
    prob = np.bincount(inv, weights=p)
    pair, succ = uniq // S, uniq % S
    counts = np.bincount(pair, minlength=S * A)
    if (counts == 0).any():
        s, a = divmod(int(np.flatnonzero(counts == 0)[0]), A)
        raise InvalidMDPError(f"transitions give no successor for state {s}, action {a}")
    K = int(counts.max())
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(uniq.size) - first[pair]
    succ_l = np.repeat(succ[first + counts - 1][:, None], K, axis=1)
    prob_l = np.zeros((S * A, K))
    succ_l[pair, slot] = succ
    prob_l[pair, slot] = prob
    if "r" in data:
        r = _numbers("r", data["r"])
    else:
        r = np.zeros((S, A))
        rrows = _numbers("rewards", data["rewards"])
        ridx = _index_rows("rewards", rrows, 3, (S, A))
        np.add.at(r, (ridx[:, 0], ridx[:, 1]), rrows.reshape(-1, 3)[:, 2])
    start = _numbers("start", data["start"]) if "start" in data else np.eye(S)[0]
    given = np.asarray(data.get("terminal", ())).tolist()
    terminal = [_int(f"terminal[{i}]", t) for i, t in enumerate(given)]
    gamma = data.get("gamma")
    name = _text("name", str(data.get("name", Path(source).stem if source != "<dict>" else "mdp")))
    return sparse_mdp(succ_l.reshape(S, A, K), prob_l.reshape(S, A, K), r, start, terminal, gamma,
                      name, reward_noise=_reward_noise(data, S, A))


def _index_triplet(key: str, k: int, values: tuple, bounds: tuple) -> tuple[int, ...]:
    out = []
    for label, v, n in zip(("s", "a", "s'"), values, bounds, strict=False):
        if not float(v).is_integer():
            raise MDPFileError(f"{key}[{k}]: {label} = {v} is not an integer index")
        i = int(v)
        if not 0 <= i < n:
            raise InvalidMDPError(f"{key}[{k}]: {label} = {i} is out of range [0, {n})")
        out.append(i)
    return tuple(out)


def load_json(path: str | os.PathLike) -> FiniteMDP:
    """Read an MDP from a JSON file in the documented format."""
    path = Path(path)
    text = read_text(path, MDPFileError)
    if not text.strip():
        raise MDPFileError(f"{path} is empty")
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise MDPFileError(f"{path} is not valid JSON: {exc.msg} at line {exc.lineno}, "
                           f"column {exc.colno}") from None
    except RecursionError:
        raise MDPFileError(f"{path} nests too deep to parse (an MDP file nests 3 levels)") \
            from None
    return mdp_from_dict(data, str(path))


def load_npz(path: str | os.PathLike) -> FiniteMDP:
    """Read an MDP from an .npz archive with the JSON format's key names (no pickles)."""
    path = checked(Path(path), MDPFileError)
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise MDPFileError(f"{path} holds one bare array (.npy), not an .npz archive of "
                               "named arrays")
        with z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise MDPFileError(f"cannot read {path} as .npz: {exc}") from None
    for key in ("n_states", "n_actions", "gamma", "name"):
        if key in data:
            if data[key].size != 1:
                raise MDPFileError(f"{path}: {key!r} must hold one value, got an array of "
                                   f"shape {data[key].shape}")
            data[key] = data[key].item()
    if "terminal" in data:
        data["terminal"] = data["terminal"].tolist()
    return mdp_from_dict(data, str(path))


def mdp_to_dict(mdp: FiniteMDP) -> dict:
    """The dense JSON form of an MDP (terminal rows already absorbing)."""
    out = {"name": mdp.name, "P": mdp.P.tolist(), "r": mdp.r.tolist(), "start": mdp.start.tolist(),
           "terminal": list(mdp.terminal_states), "states": list(mdp.state_names),
           "actions": list(mdp.action_names)}
    if mdp.gamma is not None:
        out["gamma"] = mdp.gamma
    if mdp.reward_noise is not None:
        out["reward_noise"] = [[int(s), int(a), float(mdp.reward_noise[s, a])]
                               for s, a in np.argwhere(mdp.reward_noise > 0)]
    return out


def save(mdp: FiniteMDP, path: str | os.PathLike) -> Path:
    """Write an MDP as .json or .npz (chosen by the suffix), atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    if path.suffix == ".json":
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(mdp_to_dict(mdp), f)
            f.flush()
            os.fsync(f.fileno())
    elif path.suffix == ".npz":
        d = mdp_to_dict(mdp)
        arrays = {k: np.asarray(v) for k, v in d.items() if k not in ("states", "actions")}
        arrays["states"] = np.asarray(d["states"], dtype=str)
        arrays["actions"] = np.asarray(d["actions"], dtype=str)
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
    else:
        raise MDPFileError(f"cannot write {path}: the suffix must be .json or .npz")
    os.replace(tmp, path)
    return path


def load_mdp(spec_or_file: str | os.PathLike, gamma: float | None = None) -> FiniteMDP | SparseMDP:
    """Resolve a CLI argument: an existing .json/.npz file, else a built-in spec string.
    Large ``transitions`` files and ``random-sparse`` give a ``SparseMDP``.

    ``gamma``, when given, replaces the MDP's default discount.
    """
    from pgexplore.envs.registry import from_spec  # envs import mdp: keep this import lazy

    text = os.fspath(spec_or_file)
    path = Path(text)
    if path.suffix in (".json", ".npz"):
        mdp = load_json(path) if path.suffix == ".json" else load_npz(path)
    elif _kind(path) == "file":
        raise MDPFileError(f"{path}: MDP files must end in .json or .npz")
    else:  # a spec, however long: a name no file can have is not looked up as a path
        mdp = from_spec(text)
    if gamma is not None:
        mdp = mdp.replace(gamma=gamma)
    return mdp
