name: flights
on: [push, pull_request]
jobs:
  flights:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/checkout@v4
        with:
          repository: <owner>/vtol-sitl
          path: vtol-sitl
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - run: python -m pip install ./vtol-sitl pytest pytest-xdist
      - run: python -m pytest -n 2 tests/test_my_flights.py --basetemp=vtol-artifacts --junitxml=flights.xml
      - if: failure()
        uses: actions/upload-artifact@v4
        with:
          name: vtol-artifacts
          path: |
            vtol-artifacts
            flights.xml
