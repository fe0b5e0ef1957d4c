"""What a run shows its user: result tables, the HTML report, the console summary, figures."""
