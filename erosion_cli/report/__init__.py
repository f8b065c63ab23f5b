"""What the user reads and sees: the wording of every report, --json output, figures, animations and the export of a plan."""
