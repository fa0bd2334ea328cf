"""What ``import missionsim`` shows: the public API, lazily imported, and not its helpers."""

from __future__ import annotations

import subprocess
import sys


def test_dir_shows_the_public_api_and_not_the_modules_helpers():
    code = "import missionsim; print(' '.join(dir(missionsim)))"
    names = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, timeout=120).stdout.split()
    assert {"load_scenario", "run_mission", "run_campaign", "load", "Scenario",
            "MissionResult", "ConfigError", "plugins", "__version__"} <= set(names)
    assert not {"os", "importlib", "presenters", "Any", "TYPE_CHECKING", "annotations"} & set(
        names)
    import missionsim

    for name in names:  # every name shown is there
        assert getattr(missionsim, name) is not None


def test_plugins_is_reachable_from_the_package_alone():
    code = "import missionsim; print(missionsim.plugins.register.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.strip()
    assert out == "register"
