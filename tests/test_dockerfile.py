"""The Dockerfile, checked without a Docker engine: its structure, and that everything it
copies or runs exists in the repository. CI runs its install steps in a fresh venv."""

from __future__ import annotations

import fnmatch
import json
import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "Dockerfile"


def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) pairs, continuation lines joined, comments dropped."""
    lines, current = [], ""
    for raw in DOCKERFILE.read_text().splitlines():
        stripped = raw.strip()
        if not current and (not stripped or stripped.startswith("#")):
            continue
        if stripped.endswith("\\"):
            current += stripped[:-1] + " "
            continue
        lines.append(current + stripped)
        current = ""
    assert not current, "the Dockerfile ends inside a continuation line"
    pairs = []
    for line in lines:
        keyword, _, rest = line.partition(" ")
        pairs.append((keyword.upper(), rest.strip()))
    return pairs


def stages() -> list[list[tuple[str, str]]]:
    out: list[list[tuple[str, str]]] = []
    for keyword, rest in instructions():
        if keyword == "FROM":
            out.append([])
        if out:
            out[-1].append((keyword, rest))
    return out


def env_of(stage: list[tuple[str, str]]) -> dict[str, str]:
    env = {}
    for keyword, rest in stage:
        if keyword == "ENV":
            for part in shlex.split(rest):
                key, _, value = part.partition("=")
                env[key] = value
    return env


def last(stage: list[tuple[str, str]], keyword: str) -> str:
    values = [rest for k, rest in stage if k == keyword]
    assert values, f"no {keyword} in the final stage"
    return values[-1]


def test_multi_stage_on_a_slim_python_base() -> None:
    all_stages = stages()
    assert len(all_stages) >= 2
    args = dict(re.findall(r"ARG (\w+)=(\S+)", DOCKERFILE.read_text()))
    for stage in all_stages:
        image = stage[0][1].split()[0]
        image = re.sub(r"\$\{(\w+)\}", lambda m: args[m.group(1)], image)
        assert re.fullmatch(r"python:3\.\d+-slim(-\w+)?", image), image
    final = all_stages[-1]
    assert any(k == "COPY" and "--from=" in rest for k, rest in final), "final stage copies"


def test_runs_as_a_non_root_user() -> None:
    final = stages()[-1]
    user = last(final, "USER")
    assert user not in ("root", "0") and not user.startswith("0:")
    created = " ".join(rest for k, rest in final if k == "RUN")
    assert re.search(rf"useradd .*\b{re.escape(user)}\b", created)


def test_numba_cache_is_fixed_and_warmed_at_build_time() -> None:
    build, final = stages()[0], stages()[-1]
    cache = env_of(final).get("NUMBA_CACHE_DIR")
    assert cache and cache.startswith("/"), "a fixed absolute NUMBA_CACHE_DIR"
    assert env_of(build).get("NUMBA_CACHE_DIR") == cache, "built where it is read"
    warm = [rest for k, rest in build if k == "RUN" and ".warmup()" in rest]
    assert warm, "a RUN step compiles the kernels"
    assert any(
        k == "COPY" and "--from=" in rest and rest.split()[-1] == cache for k, rest in final
    ), "the warmed cache is copied into the final stage"


def test_healthcheck_on_healthz_without_curl() -> None:
    final = stages()[-1]
    check = last(final, "HEALTHCHECK")
    assert "CMD" in check and "/healthz" in check
    assert "curl" not in check and "wget" not in check
    command = json.loads(check[check.index("CMD") + 3 :].strip())
    assert command[0] == "python"
    compile(command[2], "<healthcheck>", "exec")  # the one-liner is valid Python


def test_exposes_http_and_zenoh_and_serves_on_all_interfaces() -> None:
    final = stages()[-1]
    exposed = {port for k, rest in final if k == "EXPOSE" for port in rest.split()}
    assert {"8000", "7447"} <= exposed
    assert json.loads(last(final, "ENTRYPOINT")) == ["wayplan", "serve", "--host", "0.0.0.0"]
    assert "0.0.0.0" in env_of(final).get("WAYPLAN_ZENOH_LISTEN", ""), "Zenoh reachable too"


def _dockerignore_allows(path: str) -> bool:
    allowed = False
    for raw in (ROOT / ".dockerignore").read_text().splitlines():
        rule = raw.strip()
        if not rule or rule.startswith("#"):
            continue
        negate, pattern = rule.startswith("!"), rule.lstrip("!").rstrip("/")
        if fnmatch.fnmatch(path, pattern) or path.startswith(pattern + "/"):
            allowed = negate
    return allowed


def test_every_copy_source_exists_and_is_in_the_context() -> None:
    sources = []
    for keyword, rest in instructions():
        if keyword in ("COPY", "ADD") and "--from=" not in rest:
            parts = [p for p in shlex.split(rest) if not p.startswith("--")]
            sources += parts[:-1]
    assert sources
    for source in sources:
        assert (ROOT / source).exists(), f"COPY source {source} is missing from the repository"
        assert _dockerignore_allows(source), f"{source} is excluded by .dockerignore"


def test_run_steps_reference_what_exists() -> None:
    """The install step installs this project, and the warm-up one-liner runs as written."""
    runs = [rest for k, rest in instructions() if k == "RUN"]
    assert any(re.search(r"pip install \.(\s|$)", run) for run in runs)
    assert (ROOT / "pyproject.toml").is_file()
    warm = next(run for run in runs if ".warmup()" in run)
    code = shlex.split(warm.split("&&")[0])[-1]
    for module in re.findall(r"from (wayplan[\w.]*) import", code):
        path = ROOT / "service" / Path(*module.split("."))
        assert path.with_suffix(".py").is_file() or (path / "__init__.py").is_file(), module
    exec(compile(code, "<Dockerfile warm-up>", "exec"), {})  # cheap: the kernels are cached
