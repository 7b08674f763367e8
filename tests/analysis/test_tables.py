from larynx_sim.analysis.tables import format_table


def test_columns_align_right_under_a_rule():
    text = format_table(["a", "long_name"], [[1, 2.5], [100, "x"]])
    lines = text.splitlines()
    assert lines[0] == "  a  long_name"
    assert lines[1] == "---  ---------"
    assert lines[2] == "  1        2.5"
    assert lines[3] == "100          x"
