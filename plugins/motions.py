"""Built-in plugin: more motions (nod, look, back off) and the commands that play them."""

from pathlib import Path

from babi.intents import Command
from babi.plugins import PluginContext


def setup(ctx: PluginContext) -> None:
    ctx.add_motion_file(Path(__file__).with_name("motions.toml"))
    ctx.add_command(
        Command(
            "nod",
            {"en": ("nod", "say yes", "nod your head"), "zh": ("点头", "点点头")},
            {"en": "Yes!", "zh": "是的!"},
            "nod",
        )
    )
    ctx.add_command(
        Command(
            "look",
            {
                "en": ("look around", "camera up", "take a look", "have a look", "take a look around"),
                "zh": ("看看", "看一看"),
            },
            {"en": "Let me have a look.", "zh": "让我看看。"},
            "look",
        )
    )
    ctx.add_command(
        Command(
            "back_off", {"en": ("back off", "go back", "move back", "back up"), "zh": ("后退", "退后")}, {}, "back_off"
        )
    )
