from setuptools import find_packages, setup

PACKAGE = "mntf_eval"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mntf maintainers",
    maintainer_email="maintainers@mntf-project.org",
    description="Evaluation of mntf: start-goal pairs, coverage, Table I and Table II runners, field scores, report figures.",
    license="Apache-2.0",
)
