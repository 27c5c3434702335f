import json

from btfquilt.cli import main


def test_compress_cli_json(pebbles16_24, tmp_path, capsys) -> None:
    out = tmp_path / "p.btfc"
    rc = main([
        "compress", str(pebbles16_24), "-o", str(out), "--preset", "paper",
        "--texel-components", "8", "--quantization", "uint8", "--json",
    ])  # fmt: skip
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    for key in ("input_bytes_dense_8bit", "output_bytes", "ratio", "psnr", "psnr_heldout",
                "psnr_heldout_raw_interpolation", "rmse_linear", "seconds_compress"):  # fmt: skip
        assert key in rep
    assert rep["ratio"] > 1 and out.is_dir()
    assert rep["config"]["texel_components"] == 8


def test_compress_cli_errors(pebbles16, tmp_path, capsys) -> None:
    out = tmp_path / "q.btfc"
    assert main(["compress", str(pebbles16), "-o", str(out), "--light-order", "12"]) == 2
    err = capsys.readouterr().err
    assert "underdetermined" in err and "Traceback" not in err
    assert not out.exists()
    assert main(["compress", str(tmp_path / "none.btf.zarr"), "-o", str(out)]) == 2
