"""``sdp-drake diagnose skill-probe`` (:mod:`sdp_drake.policy.skill_probe`): a linear probe reads a
skill the features code and no more than chance of one they do not; the held-out frames are whole
other demonstrations; the probed feature is the router's input."""

import json

import numpy as np
import torch
from conftest import write_demo_file

from sdp_drake.cli import main
from sdp_drake.policy import skill_probe as probe
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.data import TrainingEpisode


def test_probe_reads_a_linearly_coded_skill_and_no_more_than_chance_of_an_absent_one():
    rng = np.random.default_rng(0)
    n, classes, dims = 2000, 8, 16
    y_fit, y_held = rng.integers(0, classes, n), rng.integers(0, classes, n)
    centres = rng.normal(0.0, 3.0, (classes, dims))
    # offset and scale far from the unit: the standardisation folded into the layer must hold
    def coded(y):
        return 100.0 + 50.0 * (centres[y] + rng.normal(0.0, 0.5, (len(y), dims)))

    assert probe.probe_accuracy(coded(y_fit), y_fit, coded(y_held), y_held, classes) > 0.98

    def noise(y):
        return 100.0 + 50.0 * rng.normal(0.0, 1.0, (len(y), dims))

    chance = 1 / classes
    bound = chance + 4 * np.sqrt(chance * (1 - chance) / n)  # four binomial standard deviations
    assert probe.probe_accuracy(noise(y_fit), y_fit, noise(y_held), y_held, classes) < bound


def _episode(source: str, skills: list[int]) -> TrainingEpisode:
    t = len(skills)
    image = np.zeros((t, 8, 8, 3), np.uint8)
    return TrainingEpisode(image, image, np.zeros((t, 8), np.float32), np.zeros((t, 7), np.float32),
                   np.array(skills), "pick up the red block", source)


def test_split_holds_out_the_last_demos_of_each_file_and_skips_unlabelled_ticks():
    episodes = [_episode(f"{f}.hdf5:demo_{i}", [0, 1, -1, 3, 4, 5]) for f in ("a", "b") for i in range(3)]
    fit, held = probe.split_frames(episodes, stride=2, holdout=1 / 3)
    assert {ep.source for ep, _ in held} == {"a.hdf5:demo_2", "b.hdf5:demo_2"}
    assert not {ep.source for ep, _ in fit} & {ep.source for ep, _ in held}
    assert sorted({t for _, t in fit}) == [0, 4]  # ticks 0, 2, 4; tick 2 is unlabelled
    assert len(fit) == 2 * 2 * 2 and len(held) == 2 * 2


def test_probed_feature_is_the_routers_input(tiny_checkpoint):
    model = load_policy(tiny_checkpoint).eval()
    rng = np.random.default_rng(1)
    ep = _episode("a.hdf5:demo_0", [0] * 5)
    size = model.image_size
    ep.static = rng.integers(0, 256, (5, size, size, 3), dtype=np.uint8)
    ep.wrist = rng.integers(0, 256, (5, size, size, 3), dtype=np.uint8)
    ep.proprio = rng.uniform(-1, 1, (5, 8)).astype(np.float32)
    frames = [(ep, t) for t in range(5)]
    pooled, routed = probe.policy_features(model, frames, batch=2)
    assert pooled.shape == (5, model.cfg.model.width)
    with torch.no_grad():
        logits = model.router.mlp(torch.as_tensor(pooled, dtype=torch.float32))
    np.testing.assert_array_equal(routed, logits.argmax(1).numpy())
    assert len(set(map(tuple, pooled.round(4)))) == 5  # each frame its own feature


def test_a_router_that_relabels_the_skills_agrees_fully(tiny_checkpoint, tmp_path, monkeypatch):
    """Routed skills 7 - expert's skill: a one-to-one relabelling, so agreement after matching and
    NMI are both 1; a router that always answers one skill shares no information with three
    distinct skills (NMI 0, scikit-learn's value too)."""
    from sklearn.metrics import normalized_mutual_info_score

    data = write_demo_file(tmp_path / "labelled.hdf5", n_demos=3, size=16)
    features = probe.policy_features
    for route, nmi in ((lambda y: 7 - y, 1.0), (lambda y: np.zeros_like(y), 0.0)):
        monkeypatch.setattr(probe, "policy_features", lambda model, frames, batch=64, route=route: (
            features(model, frames, batch)[0], route(np.array([ep.skills[t] for ep, t in frames]))))
        entry = probe.probe_checkpoints([tiny_checkpoint], [data])[str(tiny_checkpoint)]
        assert entry["router_nmi"] == nmi == normalized_mutual_info_score([0, 5, 2], route(np.array([0, 5, 2])))
        assert entry["router"] == (1.0 if nmi else round(1 / 3, 3))


def test_cli_reports_the_references_and_each_checkpoint(tiny_checkpoint, tmp_path, capsys, monkeypatch):
    """Three demos of 12 ticks labelled ``t % 8``: stride 5 probes ticks 0, 5, 10 (skills 0, 5, 2)
    of demos 0-1 and holds out demo 2's; every skill is equally frequent in fitting, so the
    majority answer is the smallest, 0, right on one held-out frame of three."""
    data = write_demo_file(tmp_path / "labelled.hdf5", n_demos=3, size=16)
    assert main(["diagnose", "skill-probe", "--checkpoint", str(tiny_checkpoint), "--data", str(data),
                 "--threads", "1"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["frames"] == {"fit": 6, "held_out": 3} and out["majority"] == round(1 / 3, 3)
    entry = out[str(tiny_checkpoint)]
    assert entry["variant"] == "sdp" and {"probe", "router", "router_nmi"} <= entry.keys()
    monkeypatch.chdir(tmp_path)  # no data/*.hdf5 here: the default finds nothing, and says so in one line
    assert main(["diagnose", "skill-probe", "--checkpoint", str(tiny_checkpoint)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no demonstrations" in err and len(err.splitlines()) == 1, err
