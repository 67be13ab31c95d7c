"""GestureRecognizer.save / load: a folder of safetensors files, no pickle, identical symbols."""

import json
import math
import pickle

import numpy as np
import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save_file

from cye.recognition import GestureRecognizer
from cye.recognition.glove import (
    HANDS,
    NOMINAL_CALIBRATION,
    GestureEvent,
    GloveCalibration,
    generate_recording,
    sample_user,
)

# the per-frame recursions are 10-50x slower with torch intra-op threads on shared cores
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    users = [sample_user(rng, i) for i in range(3)]
    train = [generate_recording(u, 8, rng) for u in users[:2]]
    script = [GestureEvent("point", "right", target=(2.0, 3.0)),
              GestureEvent("waive", "left", direction=1.0),
              GestureEvent("point", "left", target=(1.5, 2.5)),
              GestureEvent("grasp", "right")]
    new = generate_recording(users[2], script, rng)
    return train, new


def _small(**kw) -> GestureRecognizer:
    return GestureRecognizer(n_states=5, n_iter=2, filler_iter=2, filler_states=3,
                             filler_mix=2, **kw)


@pytest.fixture(scope="module")
def fitted(data):
    train, _ = data
    cal = GloveCalibration(NOMINAL_CALIBRATION.gain * 1.05, NOMINAL_CALIBRATION.offset + 2.0)
    return _small(calibration={"left": cal}, hand_scale=1.1, threshold=0.01,
                  min_duration=0.3, insertion_penalty=-15.0).fit(train)


@pytest.fixture(scope="module")
def adapted(data):
    train, new = data
    return _small().fit(train).adapt([new], kind="diag")


def _symbols(rec, recording):
    return rec.recognize(recording)


def _means(rec):
    return [m.emission.means.clone() for m in rec.models.values()]


def test_round_trip_gives_identical_symbols(tmp_path, data, fitted):
    _, new = data
    fitted.save(tmp_path / "rec")
    assert sorted(p.name for p in (tmp_path / "rec").iterdir()) == [
        "filler.safetensors", "gestures.safetensors", "recognizer.safetensors"]
    back = GestureRecognizer.load(tmp_path / "rec")
    for k in ("n_states", "n_mix", "max_jump", "covariance_type", "filler_states",
              "filler_mix", "n_iter", "filler_iter", "insertion_penalty", "threshold",
              "min_duration", "max_misfit", "beam", "hand_scale", "random_state"):
        assert getattr(back, k) == getattr(fitted, k)
    assert back.classes_ == fitted.classes_
    assert back.exit_prob_ == fitted.exit_prob_
    assert set(back.calibration) == {"left"}
    np.testing.assert_array_equal(back.calibration["left"].gain, fitted.calibration["left"].gain)
    np.testing.assert_array_equal(back.calibration["left"].offset,
                                  fitted.calibration["left"].offset)
    assert back._si is None and back.mllr_ is None and back.pointing_ == {}
    for a, b in zip(_means(fitted), _means(back), strict=True):
        assert torch.equal(a, b)
    syms = _symbols(fitted, new)
    assert syms and _symbols(back, new) == syms
    for h in HANDS:  # the offline path too
        F = fitted.features(new, h)
        assert back.decode_features(h, new.t, F, new.frames[h]) == fitted.decode_features(
            h, new.t, F, new.frames[h])


def test_adapted_state_round_trips(tmp_path, data, adapted):
    _, new = data
    assert adapted._si is not None and adapted.mllr_ is not None and adapted.pointing_
    adapted.save(tmp_path / "ad")
    back = GestureRecognizer.load(tmp_path / "ad")
    assert back.pointing_ == adapted.pointing_
    assert torch.equal(back.mllr_, adapted.mllr_)
    for a, b in zip(adapted._si, back._si, strict=True):
        assert torch.equal(a, b)
    for a, b in zip(_means(adapted), _means(back), strict=True):
        assert torch.equal(a, b)
    syms = _symbols(adapted, new)
    assert any(s.name == "point" and s.params for s in syms)  # pointing correction in use
    assert _symbols(back, new) == syms
    # the speaker-independent means came back: adapting again and resetting agree
    back.adapt([new], kind="bias")
    ref = GestureRecognizer.load(tmp_path / "ad").adapt([new], kind="bias")
    again = _small().fit(data[0]).adapt([new], kind="bias")
    for a, b, c in zip(_means(back), _means(ref), _means(again), strict=True):
        assert torch.equal(a, b) and torch.allclose(a, c)
    back.reset_adaptation()
    si = _small().fit(data[0])
    for a, b in zip(_means(back), _means(si), strict=True):
        assert torch.equal(a, b)
    assert back.pointing_ == {} and back.mllr_ is None


def test_load_never_unpickles(tmp_path, monkeypatch, data, adapted):
    _, new = data
    adapted.save(tmp_path / "ad")

    def boom(*a, **k):
        raise AssertionError("load must not unpickle")

    monkeypatch.setattr(pickle, "load", boom)
    monkeypatch.setattr(pickle, "loads", boom)
    monkeypatch.setattr(pickle, "Unpickler", boom)
    monkeypatch.setattr(torch, "load", boom)
    back = GestureRecognizer.load(tmp_path / "ad")
    monkeypatch.undo()
    assert _symbols(back, new) == _symbols(adapted, new)
    for f in (tmp_path / "ad").iterdir():  # plain safetensors with a JSON header
        with safe_open(str(f), framework="pt") as sf:
            json.loads(sf.metadata()["cye"])


def _rewrite(path, edit_header=None, drop_tensor=None, edit_tensor=None, add_tensors=None):
    with safe_open(str(path), framework="pt") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 - safe_open API
    header = json.loads(meta["cye"])
    if edit_header is not None:
        edit_header(header)
    if drop_tensor is not None:
        del tensors[drop_tensor]
    if edit_tensor is not None:
        key, value = edit_tensor
        t = tensors[key].clone()
        t.view(-1)[0] = value
        tensors[key] = t
    tensors.update(add_tensors or {})
    save_file(tensors, str(path), metadata={"cye": json.dumps(header)})


def _delete(key):
    return lambda h: h.pop(key)


def test_a_recogniser_saved_before_duration_bounds_loads_with_the_default(tmp_path, fitted):
    folder = tmp_path / "rec"
    fitted.save(folder)
    _rewrite(folder / "recognizer.safetensors", lambda h: h["config"].pop("min_duration"))
    back = GestureRecognizer.load(folder)
    assert back.min_duration == GestureRecognizer().min_duration
    assert back.min_frames(0.3) == fitted.min_frames()


def test_a_recogniser_saved_before_the_misfit_bound_loads_without_it(tmp_path, fitted):
    folder = tmp_path / "rec"
    fitted.save(folder)
    _rewrite(folder / "recognizer.safetensors", lambda h: h["config"].pop("max_misfit"))
    back = GestureRecognizer.load(folder)
    assert back.max_misfit is None  # it decodes as it did when it was saved
    assert back.spotter().max_misfit is None


@pytest.mark.parametrize("case, match", [
    ("truncated", "not a safetensors"),
    ("garbage", "not a safetensors"),
    ("truncated_gestures", "not a safetensors"),
    ("version", "recogniser version 99"),
    ("container_version", "newer"),
    ("missing_exit_prob", "lacks the entry 'exit_prob'"),
    ("missing_config", "lacks the entry 'config'"),
    ("missing_si_means", "lacks the entry 'si_means.0'"),
    ("missing_calibration", "lacks the entry 'calibration.left.gain'"),
    ("wrong_classes", "do not match"),
    ("wrong_format", "expected 'cye.GestureRecognizer'"),
    ("unknown_config", "unknown config entries"),
    ("missing_file", "filler.safetensors is missing"),
    ("classifier_key", "lacks the entry 'params'"),
    ("nan_means", r"models.0.emission.means: NaN"),
    ("negative_variance", r"models.1.emission.covars: .* <= 0"),
    ("transitions", r"models.2.log_transmat: probabilities sum to"),
    ("threshold", r"config.threshold must be a finite number in \[0, 1\]"),
    ("min_duration", r"config.min_duration must be a finite number in \[0, 1\]"),
    ("max_misfit", r"config.max_misfit must be a finite number in \[1e-09, inf\]"),
    ("n_states", r"config.n_states must be an integer >= 1"),
    ("calibration", r"calibration.left: calibration gains"),
    ("pointing", r"pointing.right must be finite"),
    ("var_floor", "var_floor must be"),
    ("filler_params", r"header field 'params' has unknown entries \['evil'\]"),
])
def test_corrupt_files_raise_value_error_naming_the_file(tmp_path, fitted, adapted, case,
                                                         match):
    rec = adapted if case == "missing_si_means" else fitted
    folder = tmp_path / "rec"
    rec.save(folder)
    main = folder / "recognizer.safetensors"
    bad = main
    if case == "truncated":
        main.write_bytes(main.read_bytes()[:-40])
    elif case == "garbage":
        main.write_bytes(b"\x00not a model at all")
    elif case == "truncated_gestures":
        bad = folder / "gestures.safetensors"
        bad.write_bytes(bad.read_bytes()[:100])
    elif case == "version":
        _rewrite(main, lambda h: h.update(recognizer_version=99))
    elif case == "container_version":
        _rewrite(main, lambda h: h.update(version=99))
    elif case == "missing_exit_prob":
        _rewrite(main, _delete("exit_prob"))
    elif case == "missing_config":
        _rewrite(main, _delete("config"))
    elif case == "missing_si_means":
        _rewrite(main, drop_tensor="si_means.0")
    elif case == "missing_calibration":
        _rewrite(main, drop_tensor="calibration.left.gain")
    elif case == "wrong_classes":
        _rewrite(main, lambda h: h.update(classes=h["classes"][::-1]))
    elif case == "wrong_format":
        _rewrite(main, lambda h: h.update(format="cye.HMMClassifier"))
    elif case == "unknown_config":
        _rewrite(main, lambda h: h["config"].update(evil="os.system"))
    elif case == "missing_file":
        bad = folder / "filler.safetensors"
        bad.unlink()
    elif case == "classifier_key":
        bad = folder / "filler.safetensors"
        _rewrite(bad, _delete("params"))
    elif case in ("nan_means", "negative_variance", "transitions", "var_floor"):
        bad = folder / "gestures.safetensors"
        key, value = {"nan_means": ("models.0.emission.means", math.nan),
                      "negative_variance": ("models.1.emission.covars", -1.0),
                      "transitions": ("models.2.log_transmat", 0.0),
                      "var_floor": ("var_floor", 0.0)}[case]
        _rewrite(bad, edit_tensor=(key, value))
    elif case == "threshold":
        _rewrite(main, lambda h: h["config"].update(threshold=2.0))
    elif case == "min_duration":
        _rewrite(main, lambda h: h["config"].update(min_duration=-0.5))
    elif case == "max_misfit":
        _rewrite(main, lambda h: h["config"].update(max_misfit=0.0))
    elif case == "n_states":
        _rewrite(main, lambda h: h["config"].update(n_states="8"))
    elif case == "calibration":
        _rewrite(main, lambda h: h.update(calibrated_hands=["left"]),
                 add_tensors={"calibration.left.gain": torch.full((22,), -1.0,
                                                                  dtype=torch.float64),
                              "calibration.left.offset": torch.zeros(22, dtype=torch.float64)})
    elif case == "pointing":
        _rewrite(main, lambda h: h.update(pointing={"right": {"pitch": math.inf, "yaw": 0}}))
    elif case == "filler_params":
        bad = folder / "filler.safetensors"
        _rewrite(bad, lambda h: h["params"].update(evil=1))
    with pytest.raises(ValueError, match=match) as exc:
        GestureRecognizer.load(folder)
    assert str(bad) in str(exc.value)


def test_bad_paths_and_unfitted(tmp_path, fitted):
    with pytest.raises(FileNotFoundError):
        GestureRecognizer.load(tmp_path / "nowhere")
    f = tmp_path / "file"
    f.write_bytes(b"x")
    with pytest.raises(ValueError, match="not a gesture recogniser folder"):
        GestureRecognizer.load(f)
    with pytest.raises(ValueError, match="not a folder"):
        fitted.save(f)
    with pytest.raises(RuntimeError, match="not fitted"):
        GestureRecognizer().save(tmp_path / "unfitted")
