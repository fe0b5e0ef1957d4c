"""The DINOv2 path: plain-torch ViT (official parameter names), ONNX export with a dynamic image size,
onnxruntime inference, the PCA foreground rule, and the errors a user can meet. No pretrained weights:
tiny random-weight models of the same family (the real configs are checked on the meta device)."""

import importlib.util
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnxruntime")
onnx = pytest.importorskip("onnx")

import torch.nn.functional as F  # noqa: E402

from nssm.views.dinov2 import (  # noqa: E402
    IMAGENET_MEAN,
    IMAGENET_STD,
    Dinov2Onnx,
    ModelError,
    ModelNotFoundError,
    ModelOutputsError,
    pca_foreground,
)
from nssm.views.vit import (  # noqa: E402
    ARCHS,
    DinoVisionTransformer,
    Dinov2Features,
    VitConfig,
    bicubic_matrix,
    build_model,
    count_parameters,
    get_config,
    load_weights,
)

from conftest import REPO  # noqa: E402

TINY = dict(dim=48, depth=3, heads=3, img_size=56)  # 4x4 pretraining grid
TINY_REG = dict(dim=48, depth=1, heads=3, img_size=56, num_registers=4, interpolate_antialias=True,
                interpolate_offset=0.0)

OFFICIAL_TOP = {"cls_token", "pos_embed", "mask_token", "patch_embed.proj.weight", "patch_embed.proj.bias",
                "norm.weight", "norm.bias"}
OFFICIAL_BLOCK0 = {
    "blocks.0.norm1.weight", "blocks.0.norm1.bias", "blocks.0.attn.qkv.weight", "blocks.0.attn.qkv.bias",
    "blocks.0.attn.proj.weight", "blocks.0.attn.proj.bias", "blocks.0.ls1.gamma", "blocks.0.norm2.weight",
    "blocks.0.norm2.bias", "blocks.0.mlp.fc1.weight", "blocks.0.mlp.fc1.bias", "blocks.0.mlp.fc2.weight",
    "blocks.0.mlp.fc2.bias", "blocks.0.ls2.gamma",
}


def _script():
    spec = importlib.util.spec_from_file_location("export_dinov2_onnx", REPO / "scripts" / "export_dinov2_onnx.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _normalise(rgb):
    x = (rgb.astype(np.float32) / 255.0 - np.asarray(IMAGENET_MEAN, np.float32)) / np.asarray(IMAGENET_STD, np.float32)
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)[None]))


def _rgb(h, w, seed=0):
    return np.random.default_rng(seed).integers(0, 256, size=(h, w, 3), dtype=np.uint8)


# ------------------------------------------------------------------ configurations and checkpoints


@pytest.mark.parametrize(
    "arch,registers,expected",
    [("vits14", False, 22_056_576), ("vits14", True, 22_058_112), ("vitb14", False, 86_580_480),
     ("vitl14", False, 304_368_640), ("vitg14", False, 1_136_480_768)],
)
def test_official_configs_have_the_published_sizes(arch, registers, expected):
    with torch.device("meta"):  # no memory: the giant model has 1.1B parameters
        model = DinoVisionTransformer(get_config(arch, registers))
    assert count_parameters(model) == expected
    names = set(model.state_dict())
    assert ("register_tokens" in names) == registers
    if arch == "vitg14":
        assert {"blocks.0.mlp.w12.weight", "blocks.0.mlp.w3.weight"} <= names
        assert model.state_dict()["blocks.0.mlp.w12.weight"].shape == (8192, 1536)
        assert len(model.blocks) == 40 and model.blocks[0].attn.heads == 24


def test_vits14_state_dict_has_official_names_and_reloads(tmp_path):
    model = build_model(get_config("vits14"), seed=1)
    sd = model.state_dict()
    assert 21e6 < count_parameters(model) < 23e6
    assert OFFICIAL_TOP <= set(sd)
    assert {k for k in sd if k.startswith("blocks.0.")} == OFFICIAL_BLOCK0
    assert len({k.split(".")[1] for k in sd if k.startswith("blocks.")}) == 12
    assert sd["pos_embed"].shape == (1, 1370, 384)
    path = tmp_path / "dinov2_vits14_pretrain.pth"
    torch.save(sd, path)
    other = load_weights(DinoVisionTransformer(get_config("vits14")), path)
    for key in ("pos_embed", "blocks.11.attn.qkv.weight", "blocks.5.ls2.gamma"):
        assert torch.equal(other.state_dict()[key], sd[key])


def test_training_checkpoint_layouts_are_unwrapped(tmp_path):
    model = build_model(VitConfig.custom(**TINY), seed=2)
    chunked = {f"backbone.{k.replace('blocks.', 'blocks.0.')}": v for k, v in model.state_dict().items()}
    chunked["dino_head.last_layer.weight"] = torch.zeros(3)
    path = tmp_path / "teacher.pth"
    torch.save({"teacher": chunked}, path)
    other = load_weights(DinoVisionTransformer(VitConfig.custom(**TINY)), path)
    assert torch.equal(other.pos_embed, model.pos_embed)


def test_wrong_checkpoint_is_refused_with_names(tmp_path):
    path = tmp_path / "tiny.pth"
    torch.save(build_model(VitConfig.custom(**TINY)).state_dict(), path)
    with pytest.raises(ModelError, match="not a checkpoint of vits14.*--arch"):
        load_weights(DinoVisionTransformer(get_config("vits14")), path)
    with pytest.raises(ModelError, match="not found"):
        load_weights(DinoVisionTransformer(VitConfig.custom(**TINY)), tmp_path / "missing.pth")
    with pytest.raises(ModelError, match="unknown DINOv2 architecture"):
        get_config("vitx14")
    assert set(ARCHS) == {"vits14", "vitb14", "vitl14", "vitg14"}


# ------------------------------------------------------------------ torch model


@pytest.mark.parametrize("n", [1, 4, 6, 32, 36, 37, 38, 64])
@pytest.mark.parametrize("antialias,offset", [(False, 0.1), (True, 0.0)])
def test_bicubic_matrix_reproduces_interpolate(n, antialias, offset):
    M = 37
    table = torch.randn(1, 4, M, M, generator=torch.Generator().manual_seed(n))
    if offset:
        ref = F.interpolate(table, scale_factor=((n + offset) / M,) * 2, mode="bicubic", antialias=antialias)
    else:
        ref = F.interpolate(table, size=(n, n), mode="bicubic", antialias=antialias)
    w = bicubic_matrix(torch.tensor(float(n)), M, offset, antialias)
    mine = torch.einsum("ai,bj,cij->cab", w, w, table[0])
    assert torch.allclose(mine, ref[0], atol=1e-4)


def test_pretraining_grid_uses_the_raw_position_table():
    model = build_model(VitConfig.custom(**TINY), seed=3)
    one = torch.tensor(4.0)
    assert torch.equal(model.interpolate_pos_encoding(one, one), model.pos_embed)
    assert model.interpolate_pos_encoding(torch.tensor(6.0), torch.tensor(3.0)).shape == (1, 19, 48)


@pytest.mark.parametrize("cfg", [TINY, TINY_REG], ids=["plain", "registers"])
def test_keys_are_the_k_slice_of_qkv_and_cls_attention_is_manual(cfg):
    model = build_model(VitConfig.custom(**cfg), seed=4)
    last = cfg["depth"] - 1
    features = Dinov2Features(model, blocks=(0, last)).eval()
    image = torch.randn(1, 3, 70, 42, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        outputs = features(image)
        skip = 1 + cfg.get("num_registers", 0)
        x = model.prepare_tokens(image)
        assert x.shape == (1, skip + 15, 48)
        manual = {}
        for i, blk in enumerate(model.blocks):
            h = blk.norm1(x)
            qkv = h @ blk.attn.qkv.weight.T + blk.attn.qkv.bias
            manual[i] = qkv[:, skip:, 48:96]
            q = qkv[..., :48].reshape(1, -1, 3, 16).transpose(1, 2)
            k = qkv[..., 48:96].reshape(1, -1, 3, 16).transpose(1, 2)
            attn = torch.softmax(q @ k.transpose(-1, -2) / 4.0, dim=-1)
            cls = attn[:, :, 0, skip:].mean(1)
            x = blk(x)
    for out, block in zip(outputs[:-1], features.blocks):
        assert out.shape == (1, 15, 48)
        torch.testing.assert_close(out, manual[block], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(outputs[-1], cls, atol=1e-6, rtol=1e-5)
    assert features.output_names == tuple(f"keys_block{b}" for b in features.blocks) + ("cls_attention",)
    subset = Dinov2Features(model, blocks=(0,), cls_heads=(0, 2)).eval()
    with torch.no_grad():
        torch.testing.assert_close(subset(image)[-1], attn[:, [0, 2], 0, skip:].mean(1), atol=1e-6, rtol=1e-5)
    with pytest.raises(ModelError, match="out of range"):
        Dinov2Features(model, blocks=(cfg["depth"],))
    with pytest.raises(ModelError, match="cls heads"):
        Dinov2Features(model, blocks=(0,), cls_heads=(3,))


# ------------------------------------------------------------------ export and onnxruntime


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The export script run once on a tiny random model (its own torch-vs-onnxruntime check included)."""
    out = tmp_path_factory.mktemp("models") / "tiny.onnx"
    rc = _script().main(["--custom", "48,3,3", "--random-weights", "--seed", "0", "--blocks", "1", "2",
                         "--out", str(out), "--check-size", "112", "84"])
    assert rc == 0
    return out


def test_export_metadata_and_outputs(exported):
    model = Dinov2Onnx(exported, threads=2)
    assert model.blocks == (1, 2) and model.patch_size == 14 and model.dim == 48 and model.random_weights
    assert model.mean == IMAGENET_MEAN and model.std == IMAGENET_STD
    meta = model.metadata
    assert meta["arch"] == "custom" and json.loads(meta["blocks"]) == [1, 2] and meta["registers"] == "0"
    assert meta["cls_block"] == "2" and meta["cls_heads"] == "all"
    proto = onnx.load(str(exported))
    assert [o.name for o in proto.graph.output] == ["keys_block1", "keys_block2", "cls_attention"]
    assert {p.key for p in proto.metadata_props} >= {"arch", "patch_size", "blocks", "dim", "registers", "mean", "std"}
    assert not exported.with_name(exported.name + ".data").exists()  # small models are one file


@pytest.mark.parametrize("hw", [(112, 84), (56, 56)])
def test_onnxruntime_matches_torch_at_any_size(exported, hw):
    model = Dinov2Onnx(exported, threads=2)
    cfg = VitConfig(**json.loads(model.metadata["config"]))  # the metadata is enough to rebuild the model
    torch_features = Dinov2Features(build_model(cfg, seed=0), blocks=(1, 2)).eval()
    rgb = _rgb(*hw)
    got = model.features(rgb)
    gh, gw = hw[0] // 14, hw[1] // 14
    with torch.no_grad():
        ref = torch_features(_normalise(rgb))
    assert set(got["keys"]) == {1, 2}
    for block, r in zip((1, 2), ref[:-1]):
        assert got["keys"][block].shape == (gh, gw, 48) and got["keys"][block].dtype == np.float32
        np.testing.assert_allclose(got["keys"][block], r[0].numpy().reshape(gh, gw, 48), atol=1e-4)
    cls = ref[-1][0].numpy().astype(np.float64)
    expected = ((cls - cls.min()) / (cls.max() - cls.min())).reshape(gh, gw)
    assert got["saliency"].shape == (gh, gw) and got["saliency"].dtype == np.float32
    np.testing.assert_allclose(got["saliency"], expected, atol=1e-4)
    assert got["saliency"].min() == 0.0 and got["saliency"].max() == 1.0
    again = model.features(rgb)  # deterministic
    assert all(np.array_equal(again["keys"][b], got["keys"][b]) for b in (1, 2))
    assert np.array_equal(again["saliency"], got["saliency"])


def test_registers_model_exports_and_matches(tmp_path):
    features = Dinov2Features(build_model(VitConfig.custom(**TINY_REG), seed=5), blocks=(0,)).eval()
    script = _script()
    script.INLINE_LIMIT_BYTES = 1000  # take the ViT-g path: weights in a side file
    path, diffs = script.export_and_verify(features, tmp_path / "reg.onnx", features.metadata(), check_hw=(70, 98))
    assert all(d["abs"] < 1e-4 for d in diffs.values()), diffs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reg.onnx", "reg.onnx.data"]
    model = Dinov2Onnx(path)
    assert model.metadata["registers"] == "4"
    rgb = _rgb(56, 42, seed=1)
    with torch.no_grad():
        ref = features(_normalise(rgb))[0][0].numpy().reshape(4, 3, 48)
    np.testing.assert_allclose(model.features(rgb)["keys"][0], ref, atol=1e-4)


def test_image_sizes_that_are_not_patch_multiples_are_refused(exported):
    model = Dinov2Onnx(exported)
    with pytest.raises(ModelError, match="multiples of the patch size 14"):
        model.features(_rgb(50, 56))
    with pytest.raises(ValueError, match="uint8"):
        model.features(np.zeros((56, 56, 3), np.float32))


# ------------------------------------------------------------------ errors


def test_missing_model_names_path_and_export_command(tmp_path):
    missing = tmp_path / "models" / "dinov2_vits14.onnx"
    with pytest.raises(ModelNotFoundError) as info:
        Dinov2Onnx(missing)
    message = str(info.value)
    assert str(missing) in message and "scripts/export_dinov2_onnx.py" in message and "--weights" in message


def test_model_with_other_outputs_is_refused(tmp_path):
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Identity", ["image"], ["features"])],
        "not_dinov2",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "H", "W"])],
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, [1, 3, "H", "W"])],
    )
    path = tmp_path / "other.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), str(path))
    with pytest.raises(ModelOutputsError) as info:
        Dinov2Onnx(path)
    message = str(info.value)
    assert "features" in message and "keys_block" in message and "cls_attention" in message and str(path) in message


def test_corrupt_model_file_is_a_model_error(tmp_path):
    path = tmp_path / "corrupt.onnx"
    path.write_bytes(b"not an onnx model")
    with pytest.raises(ModelError, match="onnxruntime cannot load"):
        Dinov2Onnx(path)


def test_export_script_reports_a_missing_checkpoint(tmp_path, capsys):
    rc = _script().main(["--arch", "vits14", "--weights", str(tmp_path / "nope.pth"), "--out", str(tmp_path / "m.onnx")])
    assert rc == 2
    assert "nope.pth" in capsys.readouterr().err
    assert not (tmp_path / "m.onnx").exists()


# ------------------------------------------------------------------ foreground rule


def _two_clusters(seed=0, d=16, na=60, nb=50):
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=d)
    direction /= np.linalg.norm(direction)
    offset = rng.normal(size=d) * 3  # clusters are not centred on the origin

    def image(n):
        label = rng.random(n) < 0.4
        keys = offset + np.where(label[:, None], 4.0, -4.0) * direction + rng.normal(scale=0.5, size=(n, d))
        saliency = np.where(label, rng.uniform(0.3, 1.0, n), rng.uniform(0.0, 0.04, n))
        saliency[:3] = 1.0 - saliency[:3] if n > 3 else saliency[:3]  # a few saliency mistakes
        return keys.astype(np.float32), saliency, label

    return image(na), image(nb)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pca_foreground_picks_the_salient_cluster_whatever_the_sign(seed):
    (ka, sa, la), (kb, sb, lb) = _two_clusters(seed)
    fg_a, fg_b = pca_foreground(ka, kb, sa, sb)
    assert fg_a.dtype == bool and fg_a.shape == (60,) and fg_b.shape == (50,)
    assert np.array_equal(fg_a, la) and np.array_equal(fg_b, lb)
    flipped = pca_foreground(-ka, -kb, sa, sb)  # PC1's sign flips with the data: same answer
    assert np.array_equal(flipped[0], fg_a) and np.array_equal(flipped[1], fg_b)
    other = pca_foreground(ka, kb, np.where(la, 0.01, 0.9), np.where(lb, 0.01, 0.9))  # the other cluster salient
    assert np.array_equal(other[0], ~la) and np.array_equal(other[1], ~lb)
    again = pca_foreground(ka, kb, sa, sb)
    assert np.array_equal(again[0], fg_a) and np.array_equal(again[1], fg_b)


def test_pca_foreground_without_salient_patches_is_deterministic():
    (ka, _, la), (kb, _, lb) = _two_clusters(3)
    zero_a, zero_b = np.zeros(len(ka)), np.zeros(len(kb))
    fg_a, fg_b = pca_foreground(ka, kb, zero_a, zero_b)
    # nothing salient: the sign making fewer patches foreground (the 40 % cluster)
    assert np.array_equal(fg_a, la) and np.array_equal(fg_b, lb)
    again = pca_foreground(ka, kb, zero_a, zero_b)
    assert np.array_equal(again[0], fg_a) and np.array_equal(again[1], fg_b)
    empty = pca_foreground(np.zeros((0, 4)), np.zeros((0, 4)), np.zeros(0), np.zeros(0))
    assert empty[0].shape == (0,) and empty[1].shape == (0,)


def test_pca_foreground_validates_shapes():
    with pytest.raises(ValueError, match="same d"):
        pca_foreground(np.zeros((3, 4)), np.zeros((3, 5)), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="saliency lengths"):
        pca_foreground(np.zeros((3, 4)), np.zeros((3, 4)), np.zeros(2), np.zeros(3))


# ------------------------------------------------------------------ the pipeline's dinov2 path


def test_vit_features_align_and_lift_through_the_dinov2_backend(exported, tmp_path):
    """vit-features -> align -> lift-matches with a random-weight ONNX model on small toy renders:
    shapes, the stored backend, and the per-pair PCA foreground rule in lift-matches."""
    import numpy as np

    from nssm.artifact import read_artifact
    from nssm.config import section_defaults
    from nssm.cli import Context
    from nssm.stages import align, intake, lift_matches, render_views, vit_features

    toy = REPO / "data" / "toy"
    render = {**section_defaults("render_views"), "n_yaw": 4, "n_roll": 1, "resolution": 112, "shadows": False}
    feats = {**section_defaults("vit_features"), "backend": "auto", "onnx_path": str(exported), "match_block": 1,
             "align_block": 2}
    for side, name in (("a", "creature_A"), ("b", "creature_B")):
        intake.run({"mesh": toy / f"{name}.off"}, tmp_path / f"intake_{side}.h5", section_defaults("intake"), Context())
        render_views.run({"intake": tmp_path / f"intake_{side}.h5"}, tmp_path / f"views_{side}.h5", render, Context())
        assert vit_features.run({"views": tmp_path / f"views_{side}.h5", "intake": tmp_path / f"intake_{side}.h5"},
                                tmp_path / f"feats_{side}.h5", feats, Context())["backend"] == "dinov2"
    art = read_artifact(tmp_path / "feats_a.h5", "vit-features")
    assert art.attrs["backend"] == "dinov2" and art.attrs["foreground_rule"] == "pca"
    assert art["match"].shape == (4, 8, 8, 48) and art["align"].shape == (4, 8, 8, 48)
    assert 0.0 <= art["saliency"].min() and art["saliency"].max() <= 1.0
    align.run({"features_a": tmp_path / "feats_a.h5", "features_b": tmp_path / "feats_b.h5"}, tmp_path / "align.h5",
              {"enabled": True}, Context())
    pair = {role: tmp_path / f"{kind}_{side}.h5" for kind, r in (("views", "views"), ("feats", "features"), ("intake", "intake"))
            for side, role in (("a", f"{r}_a"), ("b", f"{r}_b"))}
    result = lift_matches.run({**pair, "align": tmp_path / "align.h5"}, tmp_path / "matches.h5",
                              {**section_defaults("lift_matches"), "foreground_only": True},
                              Context(options={"saliency_threshold": 0.05}))
    matches = read_artifact(tmp_path / "matches.h5", "lift-matches")
    assert len(matches["src_face"]) == len(result["src_face"]) > 0
    assert np.all(matches["src_face"] >= 0) and np.allclose(matches["src_bary"].sum(1), 1)
    assert matches.attrs["backend"] == "dinov2"
