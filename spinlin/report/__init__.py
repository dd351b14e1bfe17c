"""Reports: markdown tables, deterministic JSON, the report writer (:mod:`.tables`) and figures
(:mod:`.plotting`, :mod:`.plotting_benchmark`, :mod:`.plotting_roa`, :mod:`.plotting_saturation`; the only
modules of spinlin that import matplotlib, and only when imported themselves)."""

from .tables import (OneLineParser, ReportWriter, add_size_modes, base_study_parser, dumps_json, fmt_complex, fmt_num,
                     md_matrix, md_table, parse_study_args, run_study, size_mode, study_parser, to_jsonable, write_json)

__all__ = ["fmt_num", "fmt_complex", "md_table", "md_matrix", "to_jsonable", "dumps_json", "write_json",
           "ReportWriter", "add_size_modes", "size_mode", "OneLineParser", "study_parser", "parse_study_args", "run_study",
           "base_study_parser"]
