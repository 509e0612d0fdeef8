"""Evaluation: task families, suites, result tables, plan-quality oracle and benchmark.
"""
