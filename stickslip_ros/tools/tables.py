"""The one Markdown table writer of the reports, the studies and the benchmarks."""
from __future__ import annotations


def markdown_table(header: list[str], rows: list[list[str]], title: str | None = None) -> str:
    """A Markdown table, columns padded to their widest cell; ``title`` a ``###`` heading above it."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]

    def line(cells):
        return '| ' + ' | '.join(c.ljust(w) for c, w in zip(cells, widths)) + ' |'
    lines = [line(header), '|' + '|'.join('-' * (w + 2) for w in widths) + '|', *(line(r) for r in rows)]
    return '\n'.join(([f'\n### {title}\n'] if title else []) + lines)
