"""Builds the extension ipwalk._ipwalk with the project's CMake (``pip install .``).

From a clean clone, CMake configures and builds in build-pip/cmake (tests and
benchmarks off, the interpreter running pip as the module's Python). With
IPWALK_CMAKE_BUILD_DIR set to an already configured build folder (e.g.
build/), that folder's _ipwalk target is built (a no-op when it is up to date)
and its module copied: CI does not build the C++ twice. Its Python must have
the ABI of the interpreter running pip, else the install fails saying so.
"""
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = os.path.dirname(os.path.abspath(__file__))

if importlib.util.find_spec("wheel") is None:
    # Without it setuptools fails with "invalid command 'bdist_wheel'".
    sys.exit(f"setup.py: this Python ({sys.executable}, {sys.version.split()[0]}) has no 'wheel' package, which "
             "pip install --no-build-isolation needs. Use a venv of Debian's /usr/bin/python3 (tools/setup.sh "
             "installs python3-wheel, numpy and matplotlib for it), or install wheel into this Python.")


def version():
    """The version of CMakeLists.txt's project() (also ipwalk.__version__, from the C++ module)."""
    with open(os.path.join(ROOT, "CMakeLists.txt")) as f:
        match = re.search(r"project\(ipwalk VERSION ([0-9.]+)", f.read())
    if not match:
        raise RuntimeError("CMakeLists.txt: no 'project(ipwalk VERSION x.y.z'")
    return match.group(1)


class CMakeExtension(Extension):
    def __init__(self, name):
        super().__init__(name, sources=[])


def _jobs():
    return os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL") or str(os.cpu_count() or 1)


def _run(command):
    print("setup.py: " + " ".join(command), flush=True)
    subprocess.run(command, check=True)


class CMakeBuild(build_ext):
    def run(self):
        for ext in self.extensions:
            self.build_cmake(ext)

    def _configured(self):
        """The build folder: the one given by IPWALK_CMAKE_BUILD_DIR, or build-pip/cmake configured here."""
        given = os.environ.get("IPWALK_CMAKE_BUILD_DIR")
        if given:
            given = os.path.abspath(given)
            if not os.path.isfile(os.path.join(given, "CMakeCache.txt")):
                raise RuntimeError(f"IPWALK_CMAKE_BUILD_DIR={given}: not a configured CMake build folder "
                                   "(no CMakeCache.txt); configure it first or unset the variable")
            return given
        folder = os.path.join(ROOT, "build-pip", "cmake")
        _run(["cmake", "-S", ROOT, "-B", folder, "-DCMAKE_BUILD_TYPE=Release", "-DCMAKE_CXX_FLAGS_RELEASE=-O2 -DNDEBUG",
              "-DIPWALK_BUILD_TESTS=OFF", "-DIPWALK_BUILD_BENCHMARKS=OFF", f"-DPython3_EXECUTABLE={sys.executable}"])
        return folder

    def build_cmake(self, ext):
        folder = self._configured()
        _run(["cmake", "--build", folder, "--target", "_ipwalk", "--parallel", _jobs()])
        suffix = sysconfig.get_config_var("EXT_SUFFIX")
        built = glob.glob(os.path.join(folder, "python", "ipwalk", "_ipwalk*.so"))
        wanted = [b for b in built if b.endswith(suffix)]
        if not wanted:
            raise RuntimeError(f"{folder}: no _ipwalk{suffix} for {sys.executable} (found: "
                               f"{', '.join(map(os.path.basename, built)) or 'none'}); the folder was configured for "
                               "another Python: unset IPWALK_CMAKE_BUILD_DIR to build for this one")
        target = self.get_ext_fullpath(ext.name)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(wanted[0], target)


setup(
    version=version(),
    packages=["ipwalk"],
    package_dir={"": "python"},
    ext_modules=[CMakeExtension("ipwalk._ipwalk")],
    cmdclass={"build_ext": CMakeBuild},
    options={"build": {"build_base": "build-pip"}},
    zip_safe=False,
)
