"""The two papers, computed: their cases, figures and printed numbers (`papers`)."""
