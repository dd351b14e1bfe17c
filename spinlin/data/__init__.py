"""Package data: published numbers (:mod:`.published`), the reference-simulator CSV loader
(:mod:`.reference`) and the data files listed in README.md."""
