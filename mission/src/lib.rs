//! Mission files, reference generation and the team loop (issue 4). Not built yet: empty placeholder.
