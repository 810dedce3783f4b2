"""Entry point: registers the ``additive-se`` kernel (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_kernels(register):
    register(
        "additive-se",
        "prefgrasp_kernels_additive.kernel:additive_se_kernel",
        config="prefgrasp_kernels_additive.kernel:AdditiveSEConfig",
        install_hint="pip install prefgrasp-kernels-additive",
        summary="SE + SE on the same dimensions, short and long lengthscales (sharp and smooth variation)",
    )
