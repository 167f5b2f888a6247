"""Built-in skill: the time and the date. A chat model cannot know them; the host can."""

from babi.chat.builtin import RuleSkill, clock_rules
from babi.plugins import PluginContext


def setup(ctx: PluginContext) -> None:
    ctx.add_skill(RuleSkill("clock", clock_rules()))
