"""docker/: the lock file pins every run-time dependency pyproject.toml names (and so every
package the image installs with --no-deps), and the Dockerfile installs it before the
sources, so that an edit to the code does not reinstall the dependencies."""

import tomllib
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from motion.paths import REPO_ROOT

LOCK = REPO_ROOT / "docker" / "requirements.lock"
DOCKERFILE = REPO_ROOT / "docker" / "Dockerfile"


def pins() -> dict[str, str]:
    out = {}
    for line in LOCK.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            out[canonicalize_name(name)] = version
    return out


def test_lock_pins_every_base_dependency_within_its_range():
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    locked = pins()
    for spec in project["dependencies"]:
        req = Requirement(spec)
        name = canonicalize_name(req.name)
        assert name in locked, f"{req.name} is not in docker/requirements.lock"
        assert req.specifier.contains(locked[name], prereleases=True), (spec, locked[name])
    assert "torch" not in locked  # the image serves; torch is for training only


def test_dependencies_are_installed_before_the_sources_are_copied():
    lines = [line.strip() for line in DOCKERFILE.read_text().splitlines()]
    lock_install = next(i for i, line in enumerate(lines) if "-r requirements.lock" in line)
    first_source = next(i for i, line in enumerate(lines) if line.startswith("COPY motion"))
    assert lock_install < first_source
    assert any("pip install --no-deps ." in line for line in lines)
    ignore = (REPO_ROOT / "docker" / "Dockerfile.dockerignore").read_text()
    assert "!docker/requirements.lock" in ignore


def test_compose_runs_the_single_container_and_the_scale_out_profile():
    import yaml

    from service.settings import Settings

    services = yaml.safe_load((REPO_ROOT / "docker" / "compose.yaml").read_text())["services"]
    default = [name for name, s in services.items() if "profiles" not in s]
    assert default == ["stylize"]  # `up` alone: the single container, as before
    scale_out = {name for name, s in services.items() if "scale-out" in s.get("profiles", [])}
    assert {"postgres", "redis", "minio", "api-1", "api-2", "worker"} <= scale_out
    assert services["worker"]["command"] == ["stylize", "worker"]
    assert services["worker"]["deploy"]["replicas"] == 2
    # Every STYLIZE_* variable the file sets is a setting (no typo goes unnoticed).
    fields = set(Settings.model_fields)
    for service in services.values():
        for name in service.get("environment", {}):
            if name.startswith("STYLIZE_"):
                assert name.removeprefix("STYLIZE_").lower() in fields, name


def test_the_wheel_and_the_image_ship_no_experiment_records():
    """experiments/ (runs, reports, figures) lies outside every package; the training lineage
    under model/ is excluded from the wheel and from the image's build context."""
    from setuptools import find_namespace_packages

    found = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = found["packages"]["find"]
    packages = find_namespace_packages(
        where=str(REPO_ROOT), include=found["include"], exclude=found.get("exclude", ())
    )
    assert "model.bundled" in packages
    assert not [p for p in packages if p.startswith(("experiments", "model.lineage"))]
    ignore = (REPO_ROOT / "docker" / "Dockerfile.dockerignore").read_text().splitlines()
    assert "model/lineage/**" in ignore
    assert not any(line.startswith("!experiments") for line in ignore)
    # What stays beside the bundled model is its own evaluation, not runs of other models.
    assert not (REPO_ROOT / "model" / "bundled" / "eval" / "long_run").exists()
