"""What a person sees and sends on a terminal: live progress and signals as aborts."""
