"""The laboratory experiment of the paper, as a course: student workspaces and their grader.

    forcetrace lab new DIR [--with-solutions] [--arm NAME|FILE]    a workspace (`scaffold`)
    forcetrace lab check DIR [--exercise NAME] [--json] ...        grade it (`grader`)
    forcetrace lab run DIR [--part NAME] [--param K=V] ...          trace with the student's code

The students write the fixed-point kinematics (`templates/kinematics.py.tmpl`), the serial
drivers (`interfaces.py.tmpl`) and the tracer (`tracer.py.tmpl`, over the one tracing loop
through `student_api`), and report the errors they measure (`analysis.toml.tmpl`). Student
code only ever runs in a subprocess (`sandbox`) with a time limit, behind the same safety
envelope, force watchdog and parking as every trace.
"""

EXERCISES = ("kinematics", "interfaces", "tracer", "analysis")
"""The exercises in the paper's order (section 2: kinematics and interfaces; 3: the tracer;
4: the analysis of results)."""
