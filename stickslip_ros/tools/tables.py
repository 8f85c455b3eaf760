"""The one Markdown table writer of the reports, the studies and the benchmarks."""
from __future__ import annotations


def markdown_table(
    header: list[str], rows: list[list[str]], title: str | None = None, align: bool = False
) -> str:
    """
    Return a Markdown table.

    ``align`` pads the columns to their widest cell (for a terminal), ``title`` a heading.
    """
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if align else 0 for i, h in enumerate(header)
    ]

    def line(cells):
        return '| ' + ' | '.join(c.ljust(w) for c, w in zip(cells, widths)) + ' |'
    rule = (
        '|' + '|'.join('-' * (w + 2) for w in widths) + '|'
        if align
        else '|' + '---|' * len(header)
    )
    lines = [line(header), rule, *(line(r) for r in rows)]
    return '\n'.join(([f'\n### {title}\n'] if title else []) + lines)
