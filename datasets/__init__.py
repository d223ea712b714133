"""insactor.datasets"""
