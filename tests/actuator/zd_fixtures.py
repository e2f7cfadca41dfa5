"""Shared test fixtures: the Table I wings, built through the config loader."""

import functools

import jax
import numpy as np

# Table I of Zhang & Deng (2017), f_n column (Hz): the external reference.
TABLE1_FN_HZ = np.array([35.98, 36.41, 31.76, 31.49, 33.85, 31.57, 27.83, 23.29, 24.39, 24.30])


@functools.lru_cache(maxsize=None)
def table1():
    from flapjax.actuator import load_problem

    return load_problem()


def wing(i):
    p = table1()
    return jax.tree.map(lambda x: x[i], p.wings)


def system(i, drive="voltage"):
    from flapjax.actuator import Actuator, lump

    p = table1()
    a = p.actuator
    act = Actuator(a.motor, a.gear, a.spring, drive=drive)
    return lump(wing(i), act, p.aero)
