"""The committed protobuf code (swarm_pb2.py and its type stub swarm_pb2.pyi) is what protoc makes of swarm.proto."""

import subprocess
import sys
from pathlib import Path

PROTO = Path(__file__).resolve().parents[2] / "swarm" / "proto"


def test_committed_code_and_stub_match_the_proto(tmp_path: Path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "grpc_tools.protoc",
            f"-I{PROTO}",
            f"--python_out={tmp_path}",
            f"--pyi_out={tmp_path}",
            "swarm.proto",
        ],
        check=True,
    )
    for name in ("swarm_pb2.py", "swarm_pb2.pyi"):
        assert (tmp_path / name).read_text() == (PROTO / name).read_text(), (
            f"swarm/proto/{name} differs from protoc's output: regenerate it (docs/concepts/wire.md)"
        )
