"""gymbar.precision: numbers printed at the precision they have."""
import numpy as np

from gymbar.precision import decimals_for, decimals_one, pm, pm1, tiny, whole


def test_pdg_rule_keeps_two_digits_below_355_and_one_above():
    assert decimals_for(0.0123) == 3          # 0.0123 -> "0.012": two digits
    assert decimals_for(0.0354) == 3          # still two: "0.035"
    assert decimals_for(0.0355) == 2          # one: "0.04"
    assert decimals_for(0.0099) == 3          # 990 -> 1000 with two digits: "0.010"
    assert pm(46134.0, 1234.0, group=False) == "46100 ± 1200"


def test_one_digit_rounds_to_the_standard_errors_leading_digit():
    assert decimals_one(0.00528) == 3
    assert decimals_one(0.0096) == 2           # rounds up to 0.01
    assert decimals_one(225.0) == -2
    assert pm1(0.006323, 0.00528, "rad") == "0.006 ± 0.005 rad"
    assert pm1(1.2345, 0.0096) == "1.23 ± 0.01"
    assert pm1(14753.6, 225.0, "N/m") == "14\u2009800 ± 200 N/m"
    assert pm1(-0.02473, 0.006) == "-0.025 ± 0.006"


def test_one_digit_rarely_flips_when_two_machines_differ_by_a_two_hundredth_of_a_standard_error():
    # what the diagnosis's fits on two CPUs differ by (chapter 7, make test-cross-cpu); the
    # expected share of flipped prints is spread / grid, at most 1/200 x 10 for the one-digit grid,
    # where the PDG rule's grid (two digits for 100-354) lets up to 35/200 of them flip
    rng = np.random.default_rng(7)
    se = 10.0 ** rng.uniform(-4, 3, 4000)
    value = rng.normal(0.0, 30.0, se.size) * se
    moved = value + se / 200.0
    flips_one = np.mean([pm1(a, s) != pm1(b, s) for a, b, s in zip(value, moved, se)])
    flips_pdg = np.mean([pm(a, s, group=False) != pm(b, s, group=False) for a, b, s in zip(value, moved, se)])
    assert flips_one < 0.03
    assert flips_pdg > 2 * flips_one


def test_tiny_says_below_the_floor():
    assert tiny(3e-13) == "below 1e-10"
    assert tiny(2e-6, unit="m") == "2e-6 m"


def test_whole_gives_zero_no_sign_that_the_last_bits_could_flip():
    assert [whole(x) for x in (3.4, -3.6, 0.4, -0.4, -1e-12)] == ["+3", "-4", "0", "0", "0"]
