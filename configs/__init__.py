"""insactor.configs"""
