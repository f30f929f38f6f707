"""The app's keys: one binding per action, and the help line each shows (help screen and command
palette)."""

from textual.binding import Binding

from tmaze.core.config import STARTS

BINDINGS = [  # quit and help first: a narrow terminal's footer still shows them
    Binding("q", "quit", "Quit"),
    Binding("question_mark", "help", "Help", key_display="?"),
    Binding("space", "toggle_run", "Run/Pause"),
    Binding("s", "step", "Step"),
    Binding("r", "restart", "Restart"),
    Binding("h", "next_heuristic", "Heuristic"),
    Binding("v", "next_start", "Start"),
    Binding("plus,equals_sign", "faster", "Faster", key_display="+"),
    Binding("minus", "slower", "Slower", key_display="-"),
    Binding("m", "toggle_layer('heat')", "Heat"),
    Binding("p", "toggle_layer('path')", "Path"),
    Binding("a", "toggle_layer('agents')", "Agents", show=False),
    Binding("i", "toggle_panel", "Panel"),
    Binding("n", "new_maze", "New"),
    Binding("o", "open_maze", "Open"),
    Binding("w", "save_policy", "Save"),
    Binding("c", "inspect", "Cell"),
    Binding("escape", "leave_inspector", "Leave", show=False),
    Binding("up", "move_cursor(-1, 0)", "Up", show=False),
    Binding("down", "move_cursor(1, 0)", "Down", show=False),
    Binding("left", "move_cursor(0, -1)", "Left", show=False),
    Binding("right", "move_cursor(0, 1)", "Right", show=False),
]

HELP_TEXT = {
    "toggle_run": "start or pause learning",
    "step": "learn one chunk, then pause",
    "restart": "restart learning from scratch (same maze and options)",
    "next_heuristic": "next heuristic: default, greedy, deadend, greedy-deadend (restarts)",
    "next_start": f"next start mode: {', '.join(STARTS)} (restarts)",
    "faster": "faster: larger chunks of moves between frames",
    "slower": "slower: smaller chunks, down to slow motion",
    "toggle_layer('heat')": "show or hide the value heat map (max Q per cell)",
    "toggle_layer('path')": "show or hide the greedy path from the start",
    "toggle_layer('agents')": "show or hide the agents",
    "toggle_panel": "hide or show the side panel (the maze gets the whole screen)",
    "new_maze": "a new random maze of the same size (restarts)",
    "open_maze": "open another maze file (restarts)",
    "save_policy": "save the learned policy to a file",
    "inspect": "inspect a cell (arrows or a click pick it): its values, BFS distance, path",
    "leave_inspector": "leave the cell inspector",
    "move_cursor(-1, 0)": "inspector: the cell above",
    "move_cursor(1, 0)": "inspector: the cell below",
    "move_cursor(0, -1)": "inspector: the cell to the left",
    "move_cursor(0, 1)": "inspector: the cell to the right",
    "help": "this help",
    "quit": "quit",
}
