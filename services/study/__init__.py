"""The paper's Section V study as one workflow: questionnaires, self-report, analysis, demo.

Pure code over session logs and tidy CSV files: nothing here imports zenoh or the runtime.
"""
