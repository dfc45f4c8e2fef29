"""Evaluators: turn a population's network parameters into fitness, serially or in parallel."""
