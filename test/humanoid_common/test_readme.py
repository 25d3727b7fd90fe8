"""The README's contract table names every topic and service of the contract module."""

from __future__ import annotations

from pathlib import Path

from humanoid_common import contract

README = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")


def test_readme_names_every_contract_topic_and_service() -> None:
    missing = [t for t in contract.TOPICS if f"`{t}`" not in README]
    missing += [s for s in contract.SERVICES if f"`{s}`" not in README]
    assert not missing, f"README's node table lacks {missing}"


def test_readme_starts_with_the_two_commands() -> None:
    head = README[:2500]
    assert "./scripts/demo.sh" in head and "./scripts/test.sh" in head
    ci = (Path(__file__).resolve().parents[2] / ".ci" / "run").read_text(encoding="utf-8")
    assert "./scripts/test.sh" in ci
