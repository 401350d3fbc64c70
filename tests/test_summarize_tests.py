"""scripts/summarize_tests.py: sums JUnit files, says why a case failed, fails on no test."""
import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _module():
    spec = importlib.util.spec_from_file_location("summarize_tests", os.path.join(ROOT, "scripts", "summarize_tests.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ROSUNIT_FAILED = """<?xml version="1.0" encoding="utf-8"?>
<testsuite errors="0" failures="1" name="unittest.suite.TestSuite" tests="2" time="4.2">
  <testcase classname="paced5g_control.check_estimator.EstimatorTest" name="test_estimator" time="4.1">
    <failure type="AssertionError">Traceback (most recent call last):
  File "check_estimator.py", line 150, in test_estimator
    self.assertEqual(last.rejected, 0)
AssertionError: 1 != 0</failure>
  </testcase>
  <testcase classname="paced5g_control.check_estimator.EstimatorTest" name="test_other" time="0.1"/>
</testsuite>
"""

PYTEST_SKIPPED = """<?xml version="1.0" encoding="utf-8"?>
<testsuites><testsuite name="pytest" errors="0" failures="0" skipped="1" tests="2">
  <testcase classname="t" name="a"/><testcase classname="t" name="b"><skipped message="no ros"/></testcase>
</testsuite></testsuites>
"""


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_a_failure_is_counted_and_explained(tmp_path, capsys):
    mod = _module()
    _write(tmp_path, "rosunit-estimator.xml", ROSUNIT_FAILED)
    _write(tmp_path, "unit.xml", PYTEST_SKIPPED)
    assert mod.main([str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "--- paced5g_control.check_estimator.EstimatorTest.test_estimator" in out
    assert "AssertionError: 1 != 0" in out and "self.assertEqual(last.rejected, 0)" in out
    assert out.strip().splitlines()[-1] == "2 passed, 1 failed, 1 skipped"


def test_long_messages_keep_their_start_and_end(tmp_path, capsys):
    mod = _module()
    body = "\n".join("line %d" % i for i in range(100))
    _write(tmp_path, "r.xml", ROSUNIT_FAILED.replace("Traceback (most recent call last):", body))
    mod.main([str(tmp_path)])
    out = capsys.readouterr().out
    assert "line 0\n" in out and "line 4\n" in out and "line 5\n" not in out   # the start
    assert "AssertionError: 1 != 0" in out and "line 99\n" in out           # the end
    assert "line 83\n" in out and "line 82\n" not in out   # 20 lines: 83-99 and 3 more
    assert len([x for x in out.splitlines() if x.startswith("    ")]) == mod.MESSAGE_LINES + 1  # + "..."


def test_no_test_is_a_failure(tmp_path, capsys):
    assert _module().main([str(tmp_path)]) == 1
    assert "no test ran" in capsys.readouterr().out


def test_passing_results_pass(tmp_path, capsys):
    _write(tmp_path, "unit.xml", PYTEST_SKIPPED)
    assert _module().main([str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip() == "1 passed, 0 failed, 1 skipped"
