# spinlin: `make report` and `make test` work on a fresh machine (they create .venv).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.spinlin-installed
# One BLAS thread (see spinlin/__init__.py): same bytes on every machine and in every sweep executor.
export OPENBLAS_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: install report report-full test test-all bench mutation mutation-sample clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

# The default-size studies, longest first.  `make report` runs two at a time (-j2): most scripts use one
# core, the two design-map studies use two worker processes each; on 2 cores this halves the wall time.
REPORTS := benchmark_lqr_vs_mnv zhang2019_fig7 bernardes2023_simulations region_of_attraction \
           zhang2019_design_maps reference_code_defects zhang2019_saturation zhang2019_experiments \
           mueller2016_multicopters special_cases zhang2019_monospinner
REPORT_JOBS ?= 2
.PHONY: $(addprefix report-,$(REPORTS))

report: $(STAMP)
	$(MAKE) --no-print-directory -j$(REPORT_JOBS) --output-sync=target $(addprefix report-,$(REPORTS))

$(addprefix report-,$(REPORTS)): report-%: $(STAMP)
	MPLBACKEND=Agg $(PY) analyses/$*.py --out reports/$*

# Paper-size studies.  The design maps run at 2 mm: the paper's 1 mm grid (`zhang2019_design_maps.py --full`,
# 301k hover solves) takes about an hour on 2 cores; the paper-size Fig. 7 is stored in reports/zhang2019_fig7/full
# (`zhang2019_fig7.py --full --loops kalman --sizes 0.1 --out reports/zhang2019_fig7/full`, about 18 min).
report-full: $(STAMP)
	MPLBACKEND=Agg $(PY) analyses/zhang2019_monospinner.py --out reports/zhang2019_monospinner
	MPLBACKEND=Agg $(PY) analyses/special_cases.py --out reports/special_cases
	MPLBACKEND=Agg $(PY) analyses/bernardes2023_simulations.py --full --out reports/bernardes2023_simulations
	MPLBACKEND=Agg $(PY) analyses/reference_code_defects.py --full --out reports/reference_code_defects
	MPLBACKEND=Agg $(PY) analyses/zhang2019_design_maps.py --fig6-step 0.002 --out reports/zhang2019_design_maps
	MPLBACKEND=Agg $(PY) analyses/zhang2019_fig7.py --out reports/zhang2019_fig7
	MPLBACKEND=Agg $(PY) analyses/zhang2019_saturation.py --full --out reports/zhang2019_saturation
	MPLBACKEND=Agg $(PY) analyses/benchmark_lqr_vs_mnv.py --full --out reports/benchmark_lqr_vs_mnv
	MPLBACKEND=Agg $(PY) analyses/region_of_attraction.py --full --out reports/region_of_attraction
	MPLBACKEND=Agg $(PY) analyses/zhang2019_experiments.py --full --out reports/zhang2019_experiments
	MPLBACKEND=Agg $(PY) analyses/mueller2016_multicopters.py --full --out reports/mueller2016_multicopters

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q

# Mutation testing (dev only, not in CI; hours on 2 cores): mutmut on the core modules of
# [tool.mutmut] in pyproject.toml; resumable (re-run continues where it stopped). Writes
# mutation-scores.txt (killed / total per module) and mutation-survivors.txt (one mutant a line;
# `$(VENV)/bin/mutmut show NAME` prints its diff). MUTMUT_ARGS passes options, e.g. --max-children 2.
MUTMUT_ARGS ?= --max-children 2
# One BLAS / OpenMP / numba thread: mutmut forks a worker per mutant, and a child forked while a
# thread pool holds its lock deadlocks (seen: children asleep at 0 s CPU until the wall timeout).
MUTMUT_ENV = OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 MPLBACKEND=Agg
mutation: $(STAMP)
	$(PY) -m pip install --quiet -e '.[mutation]'
	$(MUTMUT_ENV) $(VENV)/bin/mutmut run $(MUTMUT_ARGS) || true
	$(PY) tests/mutation_scores.py --mutmut $(VENV)/bin/mutmut --scores mutation-scores.txt --survivors mutation-survivors.txt

# The estimate recorded in the closing notes (about 2 h on 2 cores): a seeded sample of
# MUTANTS_PER_MODULE mutants of every core module; the table gives each module's 95 % interval.
# The first mutmut call only generates the mutants and the test statistics (one mutant run).
MUTANTS_PER_MODULE ?= 40
MUTATION_SEED ?= 2026
mutation-sample: $(STAMP)
	$(PY) -m pip install --quiet -e '.[mutation]'
	$(MUTMUT_ENV) $(VENV)/bin/mutmut run $(MUTMUT_ARGS) 'spinlin.analysis.lqr.x_zhang_costs__mutmut_1' || true
	$(PY) tests/mutation_scores.py --sample $(MUTANTS_PER_MODULE) --seed $(MUTATION_SEED) > mutants/sample.txt
	$(MUTMUT_ENV) $(VENV)/bin/mutmut run $(MUTMUT_ARGS) $$(cat mutants/sample.txt) || true
	$(PY) tests/mutation_scores.py --mutmut $(VENV)/bin/mutmut --only mutants/sample.txt --scores mutation-scores.txt --survivors mutation-survivors.txt

bench: $(STAMP)
	$(PY) analyses/bench_pipeline.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache mutants
