# Example: the bfa collision-regression suite in GitHub Actions, split over 3 machines.
# Each shard runs the cases k mod 3 == I-1 (sorted by name), writes JUnit, and uploads the
# recordings (.rrd, plan and report JSON) of its failing cases. Open a recording with
#   pip install rerun-sdk==0.36.3 && rerun failures/NAME.rrd
name: bfa check

on:
  push:
  pull_request:

jobs:
  check:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3]
    steps:
      - uses: actions/checkout@v4

      - uses: dtolnay/rust-toolchain@master
        with:
          toolchain: "1.95"

      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"

      # Builds are slow from nothing (15-20 min): keep the target folder between runs.
      - uses: actions/cache@v4
        with:
          path: |
            ~/.cargo/registry
            ~/.cargo/git
            target
          key: bfa-${{ runner.os }}-${{ hashFiles('Cargo.lock') }}
          restore-keys: bfa-${{ runner.os }}-

      - name: MuJoCo 3.17.0 (from its PyPI wheel)
        run: scripts/setup-mujoco.sh

      - name: Build
        run: cargo build --release --locked
        env:
          CARGO_TARGET_DIR: target

      - name: bfa check (shard ${{ matrix.shard }}/3)
        run: >
          target/release/bfa check validation/
          --shard ${{ matrix.shard }}/3
          --junit junit-${{ matrix.shard }}.xml
          --record-failures failures/

      - name: Upload the recordings of failing cases
        if: failure()
        uses: actions/upload-artifact@v4
        with:
          name: bfa-failures-shard-${{ matrix.shard }}
          path: failures/
          if-no-files-found: ignore

      - name: Upload JUnit
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: bfa-junit-shard-${{ matrix.shard }}
          path: junit-${{ matrix.shard }}.xml
          if-no-files-found: ignore

  # One JUnit view of all shards in the run's summary (optional).
  report:
    needs: check
    if: always()
    runs-on: ubuntu-latest
    permissions:
      checks: write
    steps:
      - uses: actions/download-artifact@v4
        with:
          pattern: bfa-junit-shard-*
          merge-multiple: true
      - uses: mikepenz/action-junit-report@v4
        with:
          report_paths: "junit-*.xml"
          check_name: bfa check
