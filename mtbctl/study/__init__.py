"""Declarative parameter studies: study files, analyses, executors, result store, reports.

``mtbctl study run STUDY.toml`` expands a study file (:mod:`mtbctl.study.spec`) into
points, runs the registered analyses (:mod:`mtbctl.study.catalogue`) on an executor
(:mod:`mtbctl.study.executors`), writes each finished chunk atomically into the SQLite
store (:mod:`mtbctl.study.store`) and ``mtbctl study report DIR`` builds Markdown and
HTML from the store alone (:mod:`mtbctl.study.report`).
"""

__all__: list[str] = []
