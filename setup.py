"""The package list, found rather than written: the user's top-level folders keep their names
and map into one package (pyproject.toml says which and why). A new subpackage of validation/
or a new folder of C sources under fmu_src/ needs no edit here."""
from setuptools import find_namespace_packages, find_packages, setup

PACKAGE = "spherical_robot"
# folder -> package; the folders of C sources are namespace packages of package data only
FOLDERS = {"validation": PACKAGE, "fmu_src": f"{PACKAGE}.fmu_src", "fmu_src/codegen": f"{PACKAGE}.codegen",
           "mujoco_model": f"{PACKAGE}.mujoco_model"}
# what of a data folder ships: sources, headers, build files, modelDescriptions, pages, licence
DATA = ["*.c", "*.h", "*.cmake", "*.xml", "*.html", "*.txt", "*.json", "CMakeLists.txt"]


def packages():
    found = {PACKAGE: "validation"}
    for name in find_packages("validation"):
        found[f"{PACKAGE}.{name}"] = "validation/" + name.replace(".", "/")
    for name in find_namespace_packages("fmu_src", exclude=["codegen", "codegen.*", "*__pycache__*"]):
        found[f"{PACKAGE}.fmu_src.{name}"] = "fmu_src/" + name.replace(".", "/")
    found.update({pkg: folder for folder, pkg in FOLDERS.items()})
    return found


PACKAGES = packages()
setup(packages=sorted(PACKAGES),
      package_dir={pkg: PACKAGES[pkg] for pkg in FOLDERS.values()},
      package_data={pkg: DATA for pkg in PACKAGES if pkg.startswith((f"{PACKAGE}.fmu_src", f"{PACKAGE}.mujoco_model"))})
