"""`python -m figures --db results.duckdb --out DIR`: every figure (HTML, PNG, SVG) and report.html."""

from figures.report import main

if __name__ == "__main__":
    main()
