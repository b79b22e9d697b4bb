# The README's bpy snippet runs as printed and writes the file format its path names (it once asked
# for .exr and got a PNG). Run shrunk: same code, a tiny resolution and 2 frames, in a subprocess.
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _snippet():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Rendering from a bpy script"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_snippet_writes_an_exr(tmp_path):
    code = _snippet()
    assert "resolution_x, scene.render.resolution_y = 640, 360" in code  # small enough to finish quickly
    out = tmp_path / "frame.exr"
    for old, new in (('"/path/to/this/repo"', repr(str(ROOT))), ("640, 360", "32, 18"),
                     ("frames = 16", "frames = 2"), ('"/tmp/frame.exr"', repr(str(out)))):
        assert old in code, old
        code = code.replace(old, new)
    env = dict(os.environ, BLENDER_USER_RESOURCES=tempfile.mkdtemp(dir=tmp_path))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert out.exists(), sorted(p.name for p in tmp_path.iterdir())
    assert out.read_bytes()[:4] == b"\x76\x2f\x31\x01", "not an OpenEXR file"
    assert not list(tmp_path.glob("frame.exr.*"))


def test_readme_shows_the_expected_picture_and_every_image_it_links_exists():
    text = (ROOT / "README.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 3, "a newcomer should see what the demo renders"
    for rel in images:
        assert (ROOT / rel).is_file(), rel
    # Every relative link of the docs points at a file that exists.
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for rel in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            assert (page.parent / rel).exists(), f"{page.relative_to(ROOT)} links {rel}"
