"""The off-board sub-commands that ``ecu-diag`` lists and forwards to the bench (which
drives the plant), with their help. They are named here, below both command lines, so
that ``ecu-diag`` lists them without loading the bench, and the bench parses them
without loading ``ecu-diag``'s command line."""

OFF_BOARD = {
    "calibrate": "derive each test's CUSUM offset and threshold from fault-free runs on the "
                 "calibration seeds (off-board tool)",
    "evaluate": "run an evaluation plan, or scenarios, through plant, frame path and ECU for "
                "each system and seed, here or on a Dask cluster, resuming from the rows "
                "already done; write report.json, report.md, figures (off-board tool)",
    "tester": "a UDS tester on ISO-TP (udsoncan): read the DTCs with their status bits, "
              "counters and freeze frames, clear them, read live data, change the session "
              "(off-board tool)",
    "structure": "structural analysis of the truck model with the Fault Diagnosis Toolbox: "
                 "MSOs, isolability, sensor placement; --road unknown takes the road grade and "
                 "the load as unknown; --concepts compares the vehicle concepts (off-board "
                 "design tool)",
}
