"""Sources of test-only plugin modules, written to a temporary folder by the tests that load them."""

import textwrap

# A defect plugin that makes every servo absurdly stiff and strong: the physics explodes on any engine.
ABSURD_GAINS = textwrap.dedent('''
    from dataclasses import dataclass, replace

    from gaitlab.api.defects import Defect
    from gaitlab.api.hookspecs import hookimpl


    @dataclass(frozen=True)
    class AbsurdGainsConfig:
        kp: float = 1e6


    class AbsurdGains(Defect):
        name = "absurd-gains"
        Config = AbsurdGainsConfig

        def modify_robot(self, robot):
            servos = lambda leg: tuple(replace(s, kp=self.config.kp, kv=0.0, torque_limit=1e9) for s in leg.servos)
            return replace(robot, legs=tuple(replace(leg, servos=servos(leg)) for leg in robot.legs))


    @hookimpl
    def gaitlab_register_defects(register):
        register("absurd-gains", AbsurdGains, description="test only: servo gains that blow up the physics")
''')
