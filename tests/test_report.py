"""compare.report: the Markdown twin keeps table columns intact."""

from steradian.compare.report import Report


def test_pipes_in_cells_do_not_split_markdown_columns():
    r = Report("t")
    r.table(["|z| bound", "verdict"], [["4.71", "pass"]])
    header, rule, row = r.to_markdown().splitlines()[2:5]
    # Unescaped pipes are the column separators: as many in every line.
    count = lambda line: line.replace("\\|", "").count("|")
    assert count(header) == count(rule) == count(row) == 3
    assert "\\|z\\| bound" in header
