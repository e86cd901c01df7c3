"""What comes in and goes out of a command: numbers read one way (`numeric`), file budgets
(`budgets`) and the guard that no output lands on the library or an input (`outputs`)."""
