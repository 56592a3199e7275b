# The wheels for the platforms this machine cannot build: not run here (there is no GitHub
# runner and no macOS or Windows in this workplace); kept ready for when the repository has
# GitHub Actions. The Linux x86_64 wheel is built and tested by `make wheel` / `make test-wheel`
# (zig, manylinux2014), which .ci/run runs on every commit.
#
# One abi3 wheel per platform serves CPython 3.11 to 3.14 (pyo3's abi3-py311).
name: wheels

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: read

jobs:
  wheel:
    name: wheel ${{ matrix.os }} ${{ matrix.target }}
    runs-on: ${{ matrix.os }}
    strategy:
      fail-fast: false
      matrix:
        include:
          - { os: ubuntu-latest, target: x86_64 }
          - { os: ubuntu-latest, target: aarch64 }
          - { os: macos-13, target: x86_64 }
          - { os: macos-14, target: aarch64 }
          - { os: windows-latest, target: x64 }
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist
          manylinux: "2014"
          sccache: "true"
      - uses: actions/upload-artifact@v4
        with:
          name: wheel-${{ matrix.os }}-${{ matrix.target }}
          path: dist/*.whl

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist/*.tar.gz

  # The quick tier against each installed wheel, on the oldest and newest CPython the abi3
  # wheel serves; the runners' own Python, no Rust used.
  test:
    needs: wheel
    runs-on: ${{ matrix.platform.os }}
    strategy:
      fail-fast: false
      matrix:
        platform:
          - { os: ubuntu-latest, wheel: wheel-ubuntu-latest-x86_64 }
          - { os: macos-14, wheel: wheel-macos-14-aarch64 }
          - { os: windows-latest, wheel: wheel-windows-latest-x64 }
        python: ["3.11", "3.14"]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - uses: actions/download-artifact@v4
        with:
          name: ${{ matrix.platform.wheel }}
          path: dist
      - name: install the wheel
        shell: bash
        run: python -m pip install "$(ls dist/*.whl)[plot,formats,sweep,test]"
      - name: the demo from an empty folder
        shell: bash
        run: mkdir demo && cd demo && dfid demo --out report && test -s report/report/summary.md
      - name: the quick tier against the installed package
        shell: bash
        env:
          DFID_TEST_INSTALLED: "1"
          # .ci/run installs every oracle (PulseAudio among them) and fails a test that would
          # skip without one; these runners have not all of them, so such tests skip here.
          CI: ""
        run: python -m pytest -m "not slow" -p no:cacheprovider
