"""The README's published figures are the committed artefacts' (docs/results/), never typed."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"


def results_module():
    spec = importlib.util.spec_from_file_location("results", ROOT / "benchmarks" / "results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_agent_table_is_the_committed_benchmark_json():
    """README.md's benchmark block equals what docs/results/benchmark.json gives, row for row."""
    results = results_module()
    readme = (ROOT / "README.md").read_text()
    data = json.loads((RESULTS / "benchmark.json").read_text())
    assert results.block(readme, "benchmark") == results.benchmark_block(data)


def test_the_readme_losses_and_agents_are_the_committed_files():
    """The README's list of where the agents lose comes from the same JSON, and its table of the
    shipped agents from their agent.json training records."""
    pytest.importorskip("yaml")
    results = results_module()
    readme = (ROOT / "README.md").read_text()
    data = json.loads((RESULTS / "benchmark.json").read_text())
    assert results.block(readme, "losses") == results.losses_block(data)
    assert results.block(readme, "agents") == results.agents_block()


def test_the_training_doc_variants_and_the_readme_training_table_are_the_committed_runs():
    results = results_module()
    doc = (ROOT / "docs" / "training.md").read_text()
    variants = json.loads((RESULTS / "variants.json").read_text())
    assert results.block(doc, "variants") == results.variants_block(variants)
    readme = (ROOT / "README.md").read_text()
    training = json.loads((RESULTS / "training.json").read_text())
    assert results.block(readme, "training") == results.training_block(training)


def test_the_baselines_doc_table_is_the_committed_benchmark_json():
    results = results_module()
    doc = (ROOT / "docs" / "baselines.md").read_text()
    data = json.loads((RESULTS / "benchmark.json").read_text())
    table = results.block(doc, "baselines")
    assert table == results.baselines_block(data)
    assert "| hover | " in table and "mpc_integral" in table


def test_the_readme_throughput_table_is_the_committed_throughput_output():
    results = results_module()
    readme = (ROOT / "README.md").read_text()
    text = (RESULTS / "throughput.txt").read_text()
    assert results.block(readme, "throughput") == results.throughput_block(text)


def test_the_committed_benchmark_covers_every_shipped_agent_and_suite():
    """The published run is the default benchmark: every suite, every baseline that applies and
    every shipped agent, 100 episodes each on the benchmark's seeds."""
    pytest.importorskip("yaml")
    from quadenv.shipped import SHIPPED_TASKS
    from quadenv.train.agents import shipped_agents
    from quadenv.train.benchmark import BenchmarkConfig

    data = json.loads((RESULTS / "benchmark.json").read_text())
    default = BenchmarkConfig()
    shipped = {env_id for env_id, _, _ in SHIPPED_TASKS}  # a user task a test imported adds its own
    assert set(data["suites"]) == {n for n, s in default.suites.items() if s.env_id in shipped}
    assert data["seeds"] == list(range(default.seed, default.seed + default.episodes))
    assert set(shipped_agents()) <= set(data["policies"])


def test_a_changed_figure_is_caught():
    """Editing one RMS error of a policy the table shows changes the block: the comparison above
    can fail."""
    results = results_module()
    from quadenv.train.benchmark import SUMMARY_OMITS

    data = json.loads((RESULTS / "benchmark.json").read_text())
    suite = next(iter(data["suites"].values()))
    policy = next(
        m for p, m in suite["policies"].items() if "skipped" not in m and p not in SUMMARY_OMITS
    )
    before = results.benchmark_block(data)
    policy["rms_error_mean"] += 0.001
    assert results.benchmark_block(data) != before
