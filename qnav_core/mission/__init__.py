"""The mission: plan, trajectory and flight run as stages and judged; its report, arrays, folder
and plots. Above planning, trajectory and flight."""
