"""Studies that run the graph many times and tabulate what happened: scripted experiments
(:mod:`.experiments`), the diagnosis's payoff for control (:mod:`.payoff`) and the fault study (:mod:`.faults`)."""
